// Views over caller buffers shared by every kernel family: row-major Eigen matrices and
// the maps the bindings build over numpy arrays (no copies). A colour image is an
// H x (3W) map of interleaved RGB rows.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace camproj {

using RowMajorU8 = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorI32 = Eigen::Matrix<std::int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

using ConstU8Map = Eigen::Map<const RowMajorU8>;
using U8Map = Eigen::Map<RowMajorU8>;
using ConstFMap = Eigen::Map<const RowMajorF>;
using FMap = Eigen::Map<RowMajorF>;
using ConstI32Map = Eigen::Map<const RowMajorI32>;
using I32Map = Eigen::Map<RowMajorI32>;
using DMap = Eigen::Map<RowMajorD>;

}  // namespace camproj
