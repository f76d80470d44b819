// The projected dots the servo tracks (seed Sec. 4.3 and 5.3: four dots projected on the
// table at the target's vertices, tracked in the wrist camera): each tracked point moved
// to the intensity centroid of its dot (camproj.servo.dots.recentre_on_dots, whose numpy
// twin is camproj.reference.dots.recentre_on_dots).
//
// dot_centroid, for a point (x, y) and a radius r >= 0 on a grey uint8 image:
// 1. The window: the (2r+1)² pixels about (round(x), round(y)) (round half to even, as
//    Python's round); none when it leaves the image.
// 2. The background b: the median of the window's border (its 8r pixels: first and last
//    row, first and last column; for r = 0 the one pixel), the mean of the two middle
//    values for an even count (numpy.median).
// 3. The peak p: the window's maximum; none when p - b < min_peak.
// 4. The weights w = max(I - (p + b) / 2, 0) (the dot above half way from the background
//    to the peak, not its halo); none when Σ w <= 0; the centroid (Σ w u / Σ w, Σ w v /
//    Σ w), u and v the pixel's column and row.
// With uint8 intensities every w is a multiple of 1/4 and every sum is exact in double, so
// the result does not depend on the order of the sums: it equals the twin's bit for bit.
#pragma once

#include <Eigen/Core>

#include "camproj/image.hpp"

namespace camproj::dots {

/// The centroid of the dot about (x, y) (header comment); false where there is none.
/// Throws std::invalid_argument for a negative r or a non-finite min_peak.
bool dot_centroid(const ConstU8Map& img, double x, double y, int r, double min_peak, double& cx,
                  double& cy);

/// Each of the n points px (n x 2, x then y) moved to its dot's centroid with its radius
/// r[i] (dot_centroid); a point without a dot, or not finite, is copied as it is. out may
/// alias px. Throws std::invalid_argument for a negative radius or a non-finite min_peak.
void recentre_on_dots(const ConstU8Map& img, const double* px, const int* r, int n, double min_peak,
                      double* out);

}  // namespace camproj::dots
