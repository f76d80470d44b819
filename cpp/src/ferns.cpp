// Random ferns keypoint recognition (camproj/ferns.hpp).
#include "camproj/ferns.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace camproj::ferns {

namespace {

using IntegralImage = Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

IntegralImage integral(const ConstU8Map& im) {
  IntegralImage S = IntegralImage::Zero(im.rows() + 1, im.cols() + 1);
  for (Eigen::Index y = 0; y < im.rows(); ++y) {
    std::int64_t row = 0;
    for (Eigen::Index x = 0; x < im.cols(); ++x) {
      row += im(y, x);
      S(y + 1, x + 1) = S(y, x + 1) + row;
    }
  }
  return S;
}

inline std::int64_t box(const IntegralImage& S, int x, int y, int r) {
  return S(y + r + 1, x + r + 1) - S(y - r, x + r + 1) - S(y + r + 1, x - r) + S(y - r, x - r);
}

// in 64-bit (keypoints are any int32, margin up to 2 kMaxRadius): no overflow
inline bool inside(std::int64_t x, std::int64_t y, std::int64_t margin, Eigen::Index W,
                   Eigen::Index H) {
  return x - margin >= 0 && y - margin >= 0 && x + margin <= W - 1 && y + margin <= H - 1;
}

// the same test on a rounded double (a warped keypoint: any finite or non-finite value),
// before any cast to int
inline bool inside_d(double x, double y, int margin, Eigen::Index W, Eigen::Index H) {
  return x - margin >= 0 && y - margin >= 0 && x + margin <= static_cast<double>(W - 1) &&
         y + margin <= static_cast<double>(H - 1);
}

// bounds of the arguments: radii, image size, model size (counts and log_prob entries)
constexpr int kMaxRadius = 1024;
constexpr std::int64_t kMaxPixels = std::int64_t{1} << 26;
constexpr std::int64_t kMaxModelEntries = std::int64_t{1} << 26;

void check_image(const ConstU8Map& im, const char* name) {
  if (static_cast<std::int64_t>(im.rows()) * im.cols() > kMaxPixels) {
    throw std::invalid_argument(std::string(name) + ": at most 2^26 pixels, got " +
                                std::to_string(im.rows()) + " x " + std::to_string(im.cols()));
  }
}

// fern indices of a keypoint at (x, y); out[m]
inline void fern_indices(const IntegralImage& S, const std::int32_t* pairs, int M, int Sd, int x,
                         int y, int r, std::int32_t* out) {
  for (int m = 0; m < M; ++m) {
    std::int32_t f = 0;
    for (int s = 0; s < Sd; ++s) {
      const std::int32_t* p = pairs + (static_cast<std::size_t>(m) * Sd + s) * 4;
      const bool bit = box(S, x + p[0], y + p[1], r) < box(S, x + p[2], y + p[3], r);
      f = (f << 1) | static_cast<std::int32_t>(bit);
    }
    out[m] = f;
  }
}

inline double round_half_up(double v) { return std::floor(v + 0.5); }

}  // namespace

RowMajorU8 warp(const ConstU8Map& T, const Eigen::Matrix<double, 2, 3>& A,
                std::uint8_t background) {
  check_image(T, "template");
  const double a = A(0, 0), b = A(0, 1), c = A(1, 0), d = A(1, 1);
  const double det = a * d - b * c;
  if (!(std::abs(det) > 1e-12) || !A.allFinite()) {
    throw std::invalid_argument("warps: each affine map must be finite and invertible");
  }
  const double i00 = d / det, i01 = -b / det, i10 = -c / det, i11 = a / det;
  const double i02 = -(i00 * A(0, 2) + i01 * A(1, 2));
  const double i12 = -(i10 * A(0, 2) + i11 * A(1, 2));
  const Eigen::Index H = T.rows(), W = T.cols();
  RowMajorU8 out(H, W);
  for (Eigen::Index v = 0; v < H; ++v) {
    for (Eigen::Index u = 0; u < W; ++u) {
      const double xs = (i00 * static_cast<double>(u) + i01 * static_cast<double>(v)) + i02;
      const double ys = (i10 * static_cast<double>(u) + i11 * static_cast<double>(v)) + i12;
      const double x0 = std::floor(xs), y0 = std::floor(ys);
      if (!(x0 >= 0 && y0 >= 0 && x0 + 1 <= static_cast<double>(W - 1) &&
            y0 + 1 <= static_cast<double>(H - 1))) {
        out(v, u) = background;
        continue;
      }
      const double fx = xs - x0, fy = ys - y0;
      const auto xi = static_cast<Eigen::Index>(x0), yi = static_cast<Eigen::Index>(y0);
      const double val =
          (((1.0 - fx) * (1.0 - fy)) * T(yi, xi) + (fx * (1.0 - fy)) * T(yi, xi + 1)) +
          ((1.0 - fx) * fy) * T(yi + 1, xi) + (fx * fy) * T(yi + 1, xi + 1);
      out(v, u) = static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, round_half_up(val))));
    }
  }
  return out;
}

IntegralImage box_sums(const ConstU8Map& image, int r) {
  if (r < 0 || r > kMaxRadius) throw std::invalid_argument("box_radius: must be in [0, 1024]");
  check_image(image, "image");
  const IntegralImage S = integral(image);
  IntegralImage B = IntegralImage::Zero(image.rows(), image.cols());
  for (Eigen::Index y = r; y + r < image.rows(); ++y)
    for (Eigen::Index x = r; x + r < image.cols(); ++x)
      B(y, x) = box(S, static_cast<int>(x), static_cast<int>(y), r);
  return B;
}

Model train(const ConstU8Map& tmpl, const ConstI32Map& keypoints, const ConstI32Map& pairs,
            int depth, const Eigen::Ref<const RowMajorD>& warps, int patch_radius, int box_radius,
            float prior, std::uint8_t background) {
  if (depth < 1 || depth > 16) throw std::invalid_argument("depth: must be in [1, 16]");
  if (pairs.cols() != 4 || pairs.rows() % depth != 0 || pairs.rows() == 0) {
    throw std::invalid_argument("pairs: expected (M*S) x 4 comparisons");
  }
  if (patch_radius < 1 || patch_radius > kMaxRadius) {
    throw std::invalid_argument("patch_radius: must be in [1, 1024], got " +
                                std::to_string(patch_radius));
  }
  if (box_radius < 0 || box_radius > kMaxRadius) {
    throw std::invalid_argument("box_radius: must be in [0, 1024], got " +
                                std::to_string(box_radius));
  }
  check_image(tmpl, "template");
  if (!(prior > 0.0f) || !std::isfinite(prior)) throw std::invalid_argument("prior: must be > 0");
  if (keypoints.cols() != 2 || keypoints.rows() < 1) {
    throw std::invalid_argument("keypoints: expected C x 2 (x, y), C >= 1");
  }
  if (warps.cols() != 6 || warps.rows() < 1) {
    throw std::invalid_argument("warps: expected W x 2 x 3 affine maps");
  }
  const std::int64_t entries = static_cast<std::int64_t>(pairs.rows() / depth) *
                               (std::int64_t{1} << depth) * keypoints.rows();
  if (entries > kMaxModelEntries) {
    throw std::invalid_argument("pairs, keypoints: M * 2^S * C = " + std::to_string(entries) +
                                " model entries, at most 2^26");
  }
  for (Eigen::Index i = 0; i < pairs.size(); ++i) {
    const std::int32_t o = pairs.data()[i];  // not std::abs: INT32_MIN
    if (o < -patch_radius || o > patch_radius) {
      throw std::invalid_argument("pairs: offsets must lie in [-patch_radius, patch_radius]");
    }
  }
  Model m;
  m.depth = depth;
  m.n_ferns = static_cast<int>(pairs.rows() / depth);
  m.n_classes = static_cast<int>(keypoints.rows());
  m.patch_radius = patch_radius;
  m.box_radius = box_radius;
  m.prior = prior;
  m.pairs.assign(pairs.data(), pairs.data() + pairs.size());
  m.keypoints = keypoints;
  const std::size_t F = std::size_t{1} << depth, C = static_cast<std::size_t>(m.n_classes);
  const std::size_t M = static_cast<std::size_t>(m.n_ferns);
  m.counts.assign(M * F * C, 0);
  m.class_samples.assign(C, 0);
  const int margin = patch_radius + box_radius;
  std::vector<std::int32_t> idx(M);
  for (Eigen::Index w = 0; w < warps.rows(); ++w) {
    Eigen::Matrix<double, 2, 3> A;
    A << warps(w, 0), warps(w, 1), warps(w, 2), warps(w, 3), warps(w, 4), warps(w, 5);
    const RowMajorU8 im = warp(tmpl, A, background);
    const ConstU8Map imap(im.data(), im.rows(), im.cols());
    const IntegralImage S = integral(imap);
    for (std::size_t c = 0; c < C; ++c) {
      const double kx = keypoints(static_cast<Eigen::Index>(c), 0);
      const double ky = keypoints(static_cast<Eigen::Index>(c), 1);
      const double xd = round_half_up((A(0, 0) * kx + A(0, 1) * ky) + A(0, 2));
      const double yd = round_half_up((A(1, 0) * kx + A(1, 1) * ky) + A(1, 2));
      if (!inside_d(xd, yd, margin, im.cols(), im.rows())) continue;  // NaN, far away too
      fern_indices(S, m.pairs.data(), m.n_ferns, depth, static_cast<int>(xd), static_cast<int>(yd),
                   box_radius, idx.data());
      for (std::size_t f = 0; f < M; ++f)
        ++m.counts[(f * F + static_cast<std::size_t>(idx[f])) * C + c];
      ++m.class_samples[c];
    }
  }
  m.log_prob.resize(m.counts.size());
  const double u = prior;
  for (std::size_t f = 0; f < M; ++f) {
    for (std::size_t b = 0; b < F; ++b) {
      for (std::size_t c = 0; c < C; ++c) {
        const std::size_t i = (f * F + b) * C + c;
        m.log_prob[i] = static_cast<float>(
            std::log((m.counts[i] + u) / (static_cast<double>(m.class_samples[c]) + F * u)));
      }
    }
  }
  return m;
}

std::vector<Match> classify(const Model& model, const ConstU8Map& image,
                            const ConstI32Map& keypoints) {
  if (keypoints.cols() != 2) throw std::invalid_argument("keypoints: expected Q x 2 (x, y)");
  check_image(image, "image");
  const IntegralImage S = integral(image);
  const std::size_t F = std::size_t{1} << model.depth,
                    C = static_cast<std::size_t>(model.n_classes);
  const int margin = model.patch_radius + model.box_radius;
  std::vector<Match> out(static_cast<std::size_t>(keypoints.rows()));
  std::vector<std::int32_t> idx(static_cast<std::size_t>(model.n_ferns));
  std::vector<float> acc(C);
  for (Eigen::Index q = 0; q < keypoints.rows(); ++q) {
    const int x = keypoints(q, 0), y = keypoints(q, 1);
    Match& mt = out[static_cast<std::size_t>(q)];
    if (!inside(x, y, margin, image.cols(), image.rows())) {
      mt = {-1, -std::numeric_limits<float>::infinity(), 0.0f};
      continue;
    }
    fern_indices(S, model.pairs.data(), model.n_ferns, model.depth, x, y, model.box_radius,
                 idx.data());
    std::fill(acc.begin(), acc.end(), 0.0f);
    for (int f = 0; f < model.n_ferns; ++f) {
      const float* row = model.log_prob.data() +
                         (static_cast<std::size_t>(f) * F + static_cast<std::size_t>(idx[f])) * C;
      for (std::size_t c = 0; c < C; ++c) acc[c] += row[c];
    }
    std::size_t best = 0;
    for (std::size_t c = 1; c < C; ++c)
      if (acc[c] > acc[best]) best = c;
    float second = -std::numeric_limits<float>::infinity();
    for (std::size_t c = 0; c < C; ++c)
      if (c != best && acc[c] > second) second = acc[c];
    mt = {static_cast<std::int32_t>(best), acc[best], C > 1 ? acc[best] - second : 0.0f};
  }
  return out;
}

}  // namespace camproj::ferns
