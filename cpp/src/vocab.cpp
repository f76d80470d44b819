// Vocabulary tree and TF-IDF database (camproj/vocab.hpp).
#include "camproj/vocab.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "camproj/plane.hpp"  // splitmix64_next

namespace camproj::vocab {

// the stream's generator lives in the plane kernels' namespace (moved there by the
// coersu merge); the draws are the same
using plane::splitmix64_next;

namespace {

constexpr std::uint64_t kGolden = 0x9E3779B97F4A7C15ULL;

// The tree's bounds (build and load): node ids are int32 and quantize() allocates
// n x levels, so the full tree 1 + k + ... + k^L must have fewer than 2^31 nodes
// (k = 10: L <= 9; k = 2: L <= 30); Lloyd steps are bounded so that a build ends.
constexpr int kMaxIterations = 1000;

// "" when k and L are within the bounds, else why not
std::string tree_bounds_error(std::int64_t k, std::int64_t L) {
  if (k < 2) return "branching: must be >= 2, got " + std::to_string(k);
  if (L < 1) return "levels: must be >= 1, got " + std::to_string(L);
  std::int64_t level = 1, total = 1;
  for (std::int64_t l = 1; l <= L; ++l) {
    level = level > (std::int64_t{1} << 31) / k ? std::int64_t{1} << 31 : level * k;  // saturate
    total += level;
    if (total >= (std::int64_t{1} << 31)) {
      return "branching, levels: the full tree (branching^levels leaves, branching = " +
             std::to_string(k) + ", levels = " + std::to_string(L) +
             ") must have fewer than 2^31 nodes";
    }
  }
  return "";
}

// sum_j (x_j - c_j)^2 in coordinate order, double arithmetic
inline double dist2(const float* x, const double* c, int dim) {
  double s = 0.0;
  for (int j = 0; j < dim; ++j) {
    const double t = static_cast<double>(x[j]) - c[j];
    s += t * t;
  }
  return s;
}

struct Builder {
  const ConstDescMap& X;
  const TreeParams& p;
  Tree& tree;
  std::vector<std::vector<double>> centres;  // per node

  int nearest(const float* x, const std::vector<double>& C, int k) const {
    int best = 0;
    double bd = std::numeric_limits<double>::infinity();
    for (int c = 0; c < k; ++c) {
      const double d = dist2(x, C.data() + static_cast<std::size_t>(c) * tree.dim, tree.dim);
      if (d < bd) {
        bd = d;
        best = c;
      }
    }
    return best;
  }

  void split(std::int32_t node, const std::vector<std::int64_t>& idx) {
    const int dim = tree.dim;
    const int k = p.branching;
    const std::size_t n = idx.size();
    if (tree.depth[node] >= p.levels || n <= static_cast<std::size_t>(k)) return;
    std::uint64_t state = p.seed + static_cast<std::uint64_t>(node + 1) * kGolden;
    std::vector<double> C(static_cast<std::size_t>(k) * dim);
    auto set_centre = [&](int c, std::int64_t row) {
      for (int j = 0; j < dim; ++j) C[static_cast<std::size_t>(c) * dim + j] = X(row, j);
    };
    // k-means++
    set_centre(0, idx[plane::splitmix64_next(state) % n]);
    std::vector<double> D2(n);
    for (std::size_t i = 0; i < n; ++i) D2[i] = dist2(X.data() + idx[i] * dim, C.data(), dim);
    for (int c = 1; c < k; ++c) {
      double total = 0.0;
      for (std::size_t i = 0; i < n; ++i) total += D2[i];
      std::size_t pick = n - 1;
      if (!(total > 0.0)) {
        pick = plane::splitmix64_next(state) % n;
      } else {
        const double u = static_cast<double>(plane::splitmix64_next(state) >> 11) * 0x1.0p-53;
        const double target = u * total;
        double cum = 0.0;
        for (std::size_t i = 0; i < n; ++i) {
          cum += D2[i];
          if (cum > target) {
            pick = i;
            break;
          }
        }
      }
      set_centre(c, idx[pick]);
      const double* cc = C.data() + static_cast<std::size_t>(c) * dim;
      for (std::size_t i = 0; i < n; ++i) {
        const double d = dist2(X.data() + idx[i] * dim, cc, dim);
        if (d < D2[i]) D2[i] = d;
      }
    }
    // Lloyd
    std::vector<int> label(n);
    std::vector<double> sums(static_cast<std::size_t>(k) * dim);
    std::vector<std::int64_t> cnt(k);
    for (int it = 0; it < p.iterations; ++it) {
      for (std::size_t i = 0; i < n; ++i) label[i] = nearest(X.data() + idx[i] * dim, C, k);
      std::fill(sums.begin(), sums.end(), 0.0);
      std::fill(cnt.begin(), cnt.end(), 0);
      for (std::size_t i = 0; i < n; ++i) {
        double* s = sums.data() + static_cast<std::size_t>(label[i]) * dim;
        const float* x = X.data() + idx[i] * dim;
        for (int j = 0; j < dim; ++j) s[j] += static_cast<double>(x[j]);
        ++cnt[label[i]];
      }
      for (int c = 0; c < k; ++c) {
        if (cnt[c] == 0) continue;
        for (int j = 0; j < dim; ++j) {
          C[static_cast<std::size_t>(c) * dim + j] =
              sums[static_cast<std::size_t>(c) * dim + j] / static_cast<double>(cnt[c]);
        }
      }
    }
    for (std::size_t i = 0; i < n; ++i) label[i] = nearest(X.data() + idx[i] * dim, C, k);
    // children, contiguous
    const std::int32_t first = static_cast<std::int32_t>(tree.first.size());
    tree.first[node] = first;
    tree.count[node] = k;
    for (int c = 0; c < k; ++c) {
      tree.first.push_back(-1);
      tree.count.push_back(0);
      tree.depth.push_back(tree.depth[node] + 1);
      centres.emplace_back(C.begin() + static_cast<std::ptrdiff_t>(c) * dim,
                           C.begin() + static_cast<std::ptrdiff_t>(c + 1) * dim);
    }
    for (int c = 0; c < k; ++c) {
      std::vector<std::int64_t> sub;
      for (std::size_t i = 0; i < n; ++i)
        if (label[i] == c) sub.push_back(idx[i]);
      split(first + c, sub);
    }
  }
};

}  // namespace

Tree build_tree(const ConstDescMap& desc, const TreeParams& params) {
  const std::string bad = tree_bounds_error(params.branching, params.levels);
  if (!bad.empty()) throw std::invalid_argument(bad);
  if (params.iterations < 0 || params.iterations > kMaxIterations) {
    throw std::invalid_argument("iterations: must be in [0, " + std::to_string(kMaxIterations) +
                                "], got " + std::to_string(params.iterations));
  }
  if (desc.rows() < 1 || desc.cols() < 1) {
    throw std::invalid_argument("descriptors: must have at least one row and one column");
  }
  if (!desc.allFinite()) throw std::invalid_argument("descriptors: must be finite");
  Tree tree;
  tree.dim = static_cast<int>(desc.cols());
  tree.branching = params.branching;
  tree.levels = params.levels;
  tree.first.push_back(-1);
  tree.count.push_back(0);
  tree.depth.push_back(0);
  Builder b{desc, params, tree, {}};
  b.centres.emplace_back(tree.dim, 0.0);
  std::vector<std::int64_t> all(static_cast<std::size_t>(desc.rows()));
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::int64_t>(i);
  b.split(0, all);
  tree.centres.resize(static_cast<Eigen::Index>(b.centres.size()), tree.dim);
  for (std::size_t i = 0; i < b.centres.size(); ++i) {
    for (int j = 0; j < tree.dim; ++j)
      tree.centres(static_cast<Eigen::Index>(i), j) = b.centres[i][j];
  }
  return tree;
}

RowMajorI32 Tree::quantize(const ConstDescMap& desc) const {
  if (desc.cols() != dim) {
    throw std::invalid_argument("descriptors: expected " + std::to_string(dim) + " columns, got " +
                                std::to_string(desc.cols()));
  }
  RowMajorI32 path = RowMajorI32::Constant(desc.rows(), levels, -1);
  for (Eigen::Index r = 0; r < desc.rows(); ++r) {
    const float* x = desc.data() + r * dim;
    std::int32_t node = 0;
    int level = 0;
    while (count[node] > 0) {
      std::int32_t best = first[node];
      double bd = std::numeric_limits<double>::infinity();
      for (std::int32_t c = first[node]; c < first[node] + count[node]; ++c) {
        const double d = dist2(x, &centres(c, 0), dim);
        if (d < bd) {
          bd = d;
          best = c;
        }
      }
      node = best;
      path(r, level++) = node;
    }
  }
  return path;
}

Database::Database(Tree tree) : tree_(std::move(tree)) {}

std::vector<std::pair<std::int32_t, std::int32_t>> Database::terms_of(
    const ConstDescMap& desc) const {
  if (!desc.allFinite()) throw std::invalid_argument("descriptors: must be finite");
  const RowMajorI32 path = tree_.quantize(desc);
  std::vector<std::int32_t> nodes;
  nodes.reserve(static_cast<std::size_t>(path.size()));
  for (Eigen::Index i = 0; i < path.size(); ++i)
    if (path.data()[i] >= 0) nodes.push_back(path.data()[i]);
  std::sort(nodes.begin(), nodes.end());
  std::vector<std::pair<std::int32_t, std::int32_t>> terms;
  for (std::int32_t v : nodes) {
    if (!terms.empty() && terms.back().first == v) {
      ++terms.back().second;
    } else {
      terms.emplace_back(v, 1);
    }
  }
  return terms;
}

std::int32_t Database::add(const ConstDescMap& desc) {
  terms_.push_back(terms_of(desc));
  finalized_ = false;
  return static_cast<std::int32_t>(terms_.size() - 1);
}

void Database::finalize() {
  const std::int64_t n_nodes = tree_.n_nodes();
  std::vector<std::int64_t> df(static_cast<std::size_t>(n_nodes), 0);
  for (const auto& t : terms_)
    for (const auto& e : t) ++df[e.first];
  const double N = static_cast<double>(terms_.size());
  weights_.assign(static_cast<std::size_t>(n_nodes), 0.0);
  for (std::int64_t i = 0; i < n_nodes; ++i) {
    if (df[i] > 0) weights_[i] = std::log(N / static_cast<double>(df[i]));
  }
  inverted_.assign(static_cast<std::size_t>(n_nodes), {});
  finalized_ = true;
  for (std::size_t d = 0; d < terms_.size(); ++d) {
    for (const auto& e : normalised(terms_[d])) {
      inverted_[e.first].emplace_back(static_cast<std::int32_t>(d), e.second);
    }
  }
}

std::vector<std::pair<std::int32_t, double>> Database::normalised(
    const std::vector<std::pair<std::int32_t, std::int32_t>>& terms) const {
  std::vector<std::pair<std::int32_t, double>> v;
  double norm = 0.0;
  for (const auto& e : terms) {
    const double w = weights_[e.first] * e.second;
    if (w > 0.0) {
      v.emplace_back(e.first, w);
      norm += w;
    }
  }
  if (norm > 0.0)
    for (auto& e : v) e.second /= norm;
  return v;
}

std::vector<std::pair<std::int32_t, double>> Database::vector(const ConstDescMap& desc) const {
  if (!finalized_) throw std::invalid_argument("database: call finalize() after add()");
  return normalised(terms_of(desc));
}

Eigen::VectorXd Database::doc_vector(std::int32_t doc) const {
  if (!finalized_) throw std::invalid_argument("database: call finalize() after add()");
  if (doc < 0 || doc >= n_docs()) throw std::invalid_argument("doc: out of range");
  Eigen::VectorXd v = Eigen::VectorXd::Zero(tree_.n_nodes());
  for (const auto& e : normalised(terms_[doc])) v[e.first] = e.second;
  return v;
}

std::vector<Hit> Database::query(const ConstDescMap& desc, int top_k) const {
  if (top_k < 1) throw std::invalid_argument("top_k: must be >= 1");
  const auto q = vector(desc);
  std::vector<double> acc(terms_.size(), 0.0);
  for (const auto& e : q) {
    for (const auto& de : inverted_[e.first]) {
      acc[de.first] += std::abs(e.second - de.second) - e.second - de.second;
    }
  }
  std::vector<Hit> hits(terms_.size());
  for (std::size_t d = 0; d < terms_.size(); ++d) {
    hits[d] = {static_cast<std::int32_t>(d), 2.0 + acc[d]};
  }
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(top_k), hits.size());
  auto less = [](const Hit& a, const Hit& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.doc < b.doc);
  };
  std::partial_sort(hits.begin(), hits.begin() + static_cast<std::ptrdiff_t>(k), hits.end(), less);
  hits.resize(k);
  return hits;
}

// ---- file format -------------------------------------------------------------------------
namespace {

constexpr char kMagic[8] = {'C', 'P', 'V', 'O', 'C', 'A', 'B', '\0'};

template <typename T>
void put(std::ofstream& f, const T& v) {
  f.write(reinterpret_cast<const char*>(&v), sizeof(T));
}

struct Reader {
  std::ifstream f;
  std::string path;
  template <typename T>
  T get(const char* what) {
    T v;
    if (!f.read(reinterpret_cast<char*>(&v), sizeof(T))) {
      throw std::invalid_argument("path: vocabulary file " + path + ": truncated while reading " +
                                  what);
    }
    return v;
  }
  void get_bytes(char* dst, std::size_t n, const char* what) {
    if (!f.read(dst, static_cast<std::streamsize>(n))) {
      throw std::invalid_argument("path: vocabulary file " + path + ": truncated while reading " +
                                  what);
    }
  }
  [[noreturn]] void fail(const std::string& why) const {
    throw std::invalid_argument("path: vocabulary file " + path + ": " + why);
  }
};

}  // namespace

void Database::save(const std::string& path) const {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::invalid_argument("path: cannot open " + path + " for writing");
  f.write(kMagic, sizeof(kMagic));
  put(f, kVersion);
  put(f, static_cast<std::int32_t>(tree_.dim));
  put(f, static_cast<std::int32_t>(tree_.branching));
  put(f, static_cast<std::int32_t>(tree_.levels));
  put(f, tree_.n_nodes());
  f.write(reinterpret_cast<const char*>(tree_.centres.data()),
          static_cast<std::streamsize>(sizeof(double) * tree_.centres.size()));
  for (const auto* arr : {&tree_.first, &tree_.count, &tree_.depth}) {
    f.write(reinterpret_cast<const char*>(arr->data()),
            static_cast<std::streamsize>(sizeof(std::int32_t) * arr->size()));
  }
  put(f, static_cast<std::int64_t>(terms_.size()));
  for (const auto& t : terms_) {
    put(f, static_cast<std::int64_t>(t.size()));
    for (const auto& e : t) {
      put(f, e.first);
      put(f, e.second);
    }
  }
  if (!f) throw std::invalid_argument("path: write to " + path + " failed");
}

Database Database::load(const std::string& path) {
  Reader r{std::ifstream(path, std::ios::binary), path};
  if (!r.f) throw std::invalid_argument("path: cannot open " + path);
  r.f.seekg(0, std::ios::end);
  const std::int64_t size = static_cast<std::int64_t>(r.f.tellg());
  r.f.seekg(0, std::ios::beg);
  char magic[8];
  r.get_bytes(magic, sizeof(magic), "the magic");
  if (std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) r.fail("not a camproj vocabulary (magic)");
  const auto version = r.get<std::uint32_t>("the version");
  if (version != kVersion) {
    r.fail("version " + std::to_string(version) + ", this build reads version " +
           std::to_string(kVersion));
  }
  Tree t;
  t.dim = r.get<std::int32_t>("dim");
  t.branching = r.get<std::int32_t>("branching");
  t.levels = r.get<std::int32_t>("levels");
  const auto n_nodes = r.get<std::int64_t>("n_nodes");
  if (t.dim < 1) r.fail("dim " + std::to_string(t.dim) + " out of range");
  const std::string bad = tree_bounds_error(t.branching, t.levels);
  if (!bad.empty()) r.fail(bad);
  if (n_nodes < 1 || n_nodes >= (std::int64_t{1} << 31) ||
      n_nodes > size / (static_cast<std::int64_t>(t.dim) * 8 + 12)) {
    r.fail("n_nodes " + std::to_string(n_nodes) + " does not fit the file size");
  }
  t.centres.resize(n_nodes, t.dim);
  r.get_bytes(reinterpret_cast<char*>(t.centres.data()), sizeof(double) * t.centres.size(),
              "the centres");
  for (auto* arr : {&t.first, &t.count, &t.depth}) {
    arr->resize(static_cast<std::size_t>(n_nodes));
    r.get_bytes(reinterpret_cast<char*>(arr->data()), sizeof(std::int32_t) * arr->size(),
                "the node table");
  }
  if (!t.centres.allFinite()) r.fail("non-finite centres");
  if (t.depth[0] != 0) r.fail("root depth is not 0");
  for (std::int64_t i = 0; i < n_nodes; ++i) {
    const std::int32_t f = t.first[i], c = t.count[i];
    if (c == 0 && f == -1) continue;
    if (c < 0 || c > t.branching || f <= i || static_cast<std::int64_t>(f) + c > n_nodes) {
      r.fail("node " + std::to_string(i) + " has children out of range");
    }
    for (std::int32_t ch = f; ch < f + c; ++ch) {
      if (t.depth[ch] != t.depth[i] + 1 || t.depth[ch] > t.levels) {
        r.fail("node " + std::to_string(ch) + " has a wrong depth");
      }
    }
  }
  Database db(std::move(t));
  const auto n_docs = r.get<std::int64_t>("n_docs");
  if (n_docs < 0 || n_docs > size / 8) r.fail("n_docs " + std::to_string(n_docs) + " out of range");
  for (std::int64_t d = 0; d < n_docs; ++d) {
    const auto n = r.get<std::int64_t>("a document's size");
    if (n < 0 || n > n_nodes) r.fail("document " + std::to_string(d) + " has a bad size");
    std::vector<std::pair<std::int32_t, std::int32_t>> terms(static_cast<std::size_t>(n));
    for (auto& e : terms) {
      e.first = r.get<std::int32_t>("a document term");
      e.second = r.get<std::int32_t>("a document term");
      if (e.first < 1 || e.first >= n_nodes || e.second < 1) {
        r.fail("document " + std::to_string(d) + " has a term out of range");
      }
    }
    db.terms_.push_back(std::move(terms));
  }
  if (r.f.peek() != std::char_traits<char>::eof()) r.fail("trailing bytes after the documents");
  db.finalize();
  return db;
}

}  // namespace camproj::vocab
