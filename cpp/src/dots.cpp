// The dots' intensity centroids (camproj/dots.hpp).
#include "camproj/dots.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace camproj::dots {

namespace {

/// The k-th smallest (0-based) of the values counted in hist (256 bins).
int kth(const std::array<int, 256>& hist, int k) {
  int seen = 0;
  for (int value = 0; value < 256; ++value) {
    seen += hist[value];
    if (seen > k) return value;
  }
  return 255;
}

}  // namespace

bool dot_centroid(const ConstU8Map& img, double x, double y, int r, double min_peak, double& cx,
                  double& cy) {
  if (r < 0) throw std::invalid_argument("radius_px: must be >= 0");
  if (!std::isfinite(min_peak)) throw std::invalid_argument("min_peak: must be finite");
  if (!(std::isfinite(x) && std::isfinite(y))) return false;
  const double H = static_cast<double>(img.rows()), W = static_cast<double>(img.cols());
  // round half to even (the default rounding mode), as Python's round()
  const double xr = std::nearbyint(x), yr = std::nearbyint(y);
  if (xr - r < 0 || yr - r < 0 || xr + r + 1 > W || yr + r + 1 > H) return false;
  const Eigen::Index x0 = static_cast<Eigen::Index>(xr) - r;
  const Eigen::Index y0 = static_cast<Eigen::Index>(yr) - r;
  const Eigen::Index n = 2 * static_cast<Eigen::Index>(r) + 1;
  // 2. the border's median by counting (uint8 values)
  std::array<int, 256> hist{};
  int peak = 0;
  for (Eigen::Index v = 0; v < n; ++v) {
    const std::uint8_t* row = img.data() + (y0 + v) * img.cols() + x0;
    const bool edge = v == 0 || v == n - 1;
    for (Eigen::Index u = 0; u < n; ++u) {
      peak = row[u] > peak ? row[u] : peak;
      if (edge || u == 0 || u == n - 1) ++hist[row[u]];
    }
  }
  const int count = r == 0 ? 1 : 8 * r;
  const double background =
      count % 2 ? kth(hist, count / 2)
                : 0.5 * (static_cast<double>(kth(hist, count / 2 - 1)) + kth(hist, count / 2));
  if (static_cast<double>(peak) - background < min_peak) return false;
  // 4. the weights and their moments: multiples of 1/4, exact sums
  const double half = 0.5 * (static_cast<double>(peak) + background);
  double m = 0, mu = 0, mv = 0;
  for (Eigen::Index v = 0; v < n; ++v) {
    const std::uint8_t* row = img.data() + (y0 + v) * img.cols() + x0;
    double row_m = 0, row_mu = 0;
    for (Eigen::Index u = 0; u < n; ++u) {
      const double w = std::max(static_cast<double>(row[u]) - half, 0.0);
      row_m += w;
      row_mu += w * static_cast<double>(x0 + u);
    }
    m += row_m;
    mu += row_mu;
    mv += row_m * static_cast<double>(y0 + v);
  }
  if (!(m > 0)) return false;
  cx = mu / m;
  cy = mv / m;
  return true;
}

void recentre_on_dots(const ConstU8Map& img, const double* px, const int* r, int n, double min_peak,
                      double* out) {
  if (!std::isfinite(min_peak)) throw std::invalid_argument("min_peak: must be finite");
  for (int i = 0; i < n; ++i) {
    if (r[i] < 0) throw std::invalid_argument("radius_px: must be >= 0");
  }
  for (int i = 0; i < n; ++i) {
    const double x = px[2 * i], y = px[2 * i + 1];
    double cx = x, cy = y;
    dot_centroid(img, x, y, r[i], min_peak, cx, cy);
    out[2 * i] = cx;
    out[2 * i + 1] = cy;
  }
}

}  // namespace camproj::dots
