// Vocabulary tree (Nister and Stewenius, "Scalable recognition with a vocabulary tree",
// CVPR 2006): the template retrieval of seed 003 §III-B (its SRVT).
//
// Tree: hierarchical k-means over float descriptors (N x D, e.g. SIFT D = 128). Node 0 is
// the root; a node with more than `branching` points at depth < `levels` is split by
// k-means into `branching` children, allocated contiguously at the end of the node list
// when the node is split, then built depth-first in child order. Per node:
// * draws: a splitmix64 state seeded with seed + (node + 1) * 0x9E3779B97F4A7C15 (mod 2^64);
// * k-means++ init (Arthur and Vassilvitskii, SODA 2007): the first centre is point
//   next() % n; each further centre is the first point whose running sum of D² (squared
//   distance to the nearest chosen centre, summed in point order) exceeds u * total, u =
//   (next() >> 11) * 2^-53 (point next() % n when the total is 0);
// * `iterations` Lloyd steps: assign each point to its nearest centre (first minimum),
//   centre = mean of its points (sums in point order; an empty cluster keeps its centre);
// * the points are then split by a last assignment.
// Squared distances are sums over the D coordinates, in coordinate order, in double
// arithmetic: sum_j (x_j - c_j)² — the numpy twin (camproj.reference.vocab) does the
// same operations in the same order and builds the same tree bit for bit.
//
// Quantisation: from the root, the nearest child (first minimum) until a leaf; the path
// is the list of visited nodes below the root.
//
// Database: one document per template image. Term m_i of node i = the number of the
// document's descriptors whose path passes node i (every level). On finalize():
// w_i = ln(N / N_i), N documents, N_i of them with m_i > 0; d_i = m_i w_i, L1-normalised.
// A query q is built the same way; its distance to document d is
// |q - d|_1 = 2 + sum_{i: q_i != 0, d_i != 0} (|q_i - d_i| - |q_i| - |d_i|), accumulated
// over the inverted files of the query's nodes (Nister and Stewenius, Sec. 4).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "camproj/image.hpp"

namespace camproj::vocab {

using ConstDescMap = Eigen::Map<const RowMajorF>;

struct TreeParams {
  int branching = 10;
  int levels = 5;
  int iterations = 10;
  std::uint64_t seed = 0;
};

struct Tree {
  int dim = 0;
  int branching = 0;
  int levels = 0;
  RowMajorD centres;                // n_nodes x dim; the root's row is zero
  std::vector<std::int32_t> first;  // first child (-1 for a leaf)
  std::vector<std::int32_t> count;  // number of children (0 for a leaf)
  std::vector<std::int32_t> depth;  // root 0

  std::int64_t n_nodes() const { return static_cast<std::int64_t>(first.size()); }
  /// Path below the root of each descriptor: n x levels node ids, -1 padded.
  RowMajorI32 quantize(const ConstDescMap& desc) const;
};

/// Raises std::invalid_argument for bad parameters or an empty / non-finite input.
Tree build_tree(const ConstDescMap& desc, const TreeParams& params);

struct Hit {
  std::int32_t doc;
  double distance;  // |q - d|_1 in [0, 2]
};

class Database {
 public:
  explicit Database(Tree tree);
  const Tree& tree() const { return tree_; }
  /// Adds a document (its descriptors); returns its id. Invalidates finalize().
  std::int32_t add(const ConstDescMap& desc);
  /// Computes the weights, the document vectors and the inverted files.
  void finalize();
  bool finalized() const { return finalized_; }
  std::int32_t n_docs() const { return static_cast<std::int32_t>(terms_.size()); }
  const std::vector<double>& weights() const { return weights_; }
  /// The L1-normalised weighted vector of a descriptor set: sorted (node, value) pairs.
  std::vector<std::pair<std::int32_t, double>> vector(const ConstDescMap& desc) const;
  /// Dense document vector (n_nodes).
  Eigen::VectorXd doc_vector(std::int32_t doc) const;
  /// The top_k documents by increasing distance (ties: lower id first).
  std::vector<Hit> query(const ConstDescMap& desc, int top_k) const;
  /// Binary file: magic "CPVOCAB", version, the tree, each document's terms.
  void save(const std::string& path) const;
  /// Raises std::invalid_argument naming what is wrong with a malformed file.
  static Database load(const std::string& path);

  static constexpr std::uint32_t kVersion = 1;

 private:
  std::vector<std::pair<std::int32_t, double>> normalised(
      const std::vector<std::pair<std::int32_t, std::int32_t>>& terms) const;
  std::vector<std::pair<std::int32_t, std::int32_t>> terms_of(const ConstDescMap& desc) const;

  Tree tree_;
  std::vector<std::vector<std::pair<std::int32_t, std::int32_t>>> terms_;  // per doc
  std::vector<double> weights_;
  std::vector<std::vector<std::pair<std::int32_t, double>>> inverted_;  // per node
  bool finalized_ = false;
};

}  // namespace camproj::vocab
