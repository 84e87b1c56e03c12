#include "msvs/control/keypoints.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <bit>
#include <cmath>
#include <numeric>

namespace msvs {

namespace {

constexpr int kPatch = 15;   // the orientation disc's and the pattern's half size
constexpr int kMargin = 22;  // a rotated pair stays within 13 * sqrt(2) < 19 pixels; the Harris window 3
constexpr int kPairs = 256;

// The 16 pixels of the radius-3 Bresenham circle, in order around it.
constexpr int kCircle[16][2] = {{0, -3}, {1, -3}, {2, -2}, {3, -1}, {3, 0},  {3, 1},   {2, 2},   {1, 3},
                                {0, 3},  {-1, 3}, {-2, 2}, {-3, 1}, {-3, 0}, {-3, -1}, {-2, -2}, {-1, -3}};

// A fixed, platform-independent random source (xorshift64*) for the pattern and RANSAC.
class Xorshift {
 public:
  explicit Xorshift(std::uint64_t s) : s_(s) {}
  std::uint64_t next() {
    s_ ^= s_ >> 12U;
    s_ ^= s_ << 25U;
    s_ ^= s_ >> 27U;
    return s_ * 0x2545F4914F6CDD1DULL;
  }
  double uniform() { return static_cast<double>(next() >> 11U) * (1.0 / 9007199254740992.0); }

 private:
  std::uint64_t s_;
};

struct Pair {
  float x1, y1, x2, y2;
};

// BRIEF's G II pattern: both points of a pair from an isotropic Gaussian of sigma S / 5 over the
// S x S patch (S = 31), clipped to +-13 so that any rotation stays inside the margin.
const std::array<Pair, kPairs>& pattern() {
  static const std::array<Pair, kPairs> p = [] {
    std::array<Pair, kPairs> out{};
    Xorshift g(0x4F52422D4C495445ULL);  // "ORB-LITE"
    auto normal = [&] {
      double u1 = g.uniform();
      while (u1 <= 1e-300) u1 = g.uniform();
      return std::sqrt(-2 * std::log(u1)) * std::cos(2 * 3.14159265358979323846 * g.uniform());
    };
    auto coord = [&] { return static_cast<float>(std::clamp(std::round(normal() * 31.0 / 5.0), -13.0, 13.0)); };
    for (auto& q : out) {
      do {
        q = {coord(), coord(), coord(), coord()};
      } while (q.x1 == q.x2 && q.y1 == q.y2);
    }
    return out;
  }();
  return p;
}

// Bilinear downsampling of `in` by `f` (after a [1 2 1] / 4 smoothing), and its mask (nearest).
void downsample(const Image& in, const Mask& min, double f, Image& tmp, Image& out, Mask& mout) {
  const int W = in.width(), H = in.height();
  tmp = Image(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int ym = std::max(0, y - 1), yp = std::min(H - 1, y + 1);
      const int xm = std::max(0, x - 1), xp = std::min(W - 1, x + 1);
      const float v = 4 * in(y, x) + 2 * (in(ym, x) + in(yp, x) + in(y, xm) + in(y, xp)) + in(ym, xm) + in(ym, xp) +
                      in(yp, xm) + in(yp, xp);
      tmp(y, x) = v / 16.0F;
    }
  const int w = static_cast<int>(std::lround(W / f)), h = static_cast<int>(std::lround(H / f));
  out = Image(w, h);
  mout = Mask(w, h, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double sx = std::clamp((x + 0.5) * f - 0.5, 0.0, W - 1.001),
                   sy = std::clamp((y + 0.5) * f - 0.5, 0.0, H - 1.001);
      const int x0 = static_cast<int>(sx), y0 = static_cast<int>(sy);
      const auto fx = static_cast<float>(sx - x0), fy = static_cast<float>(sy - y0);
      const float top = tmp(y0, x0) + fx * (tmp(y0, x0 + 1) - tmp(y0, x0));
      const float bot = tmp(y0 + 1, x0) + fx * (tmp(y0 + 1, x0 + 1) - tmp(y0 + 1, x0));
      out(y, x) = top + fy * (bot - top);
      mout(y, x) = min(static_cast<int>(std::lround(sy)), static_cast<int>(std::lround(sx)));
    }
}

// A 5 x 5 binomial smoothing (the descriptor's tests compare smoothed pixels, as BRIEF's do).
void smooth5(const Image& in, Image& tmp, Image& out) {
  const int W = in.width(), H = in.height();
  constexpr float k[5] = {1 / 16.0F, 4 / 16.0F, 6 / 16.0F, 4 / 16.0F, 1 / 16.0F};
  tmp = Image(W, H);
  out = Image(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float s = 0;
      for (int i = -2; i <= 2; ++i) s += k[i + 2] * in(y, std::clamp(x + i, 0, W - 1));
      tmp(y, x) = s;
    }
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float s = 0;
      for (int i = -2; i <= 2; ++i) s += k[i + 2] * tmp(std::clamp(y + i, 0, H - 1), x);
      out(y, x) = s;
    }
}

// FAST-9: nine contiguous circle pixels all brighter than p + t, or all darker than p - t.
bool fast9(const Image& im, int x, int y, float t) {
  const float c = im(y, x);
  int state[16];
  int brighter = 0, darker = 0;
  for (int i = 0; i < 16; ++i) {
    const float v = im(y + kCircle[i][1], x + kCircle[i][0]);
    state[i] = v > c + t ? 1 : v < c - t ? -1 : 0;
    brighter += state[i] == 1;
    darker += state[i] == -1;
  }
  for (const int want : {1, -1}) {
    if ((want == 1 ? brighter : darker) < 9) continue;
    int run = 0;
    for (int i = 0; i < 25; ++i) {
      run = state[i % 16] == want ? run + 1 : 0;
      if (run >= 9) return true;
    }
  }
  return false;
}

float harris(const Image& im, int x, int y) {
  double a = 0, b = 0, c = 0;
  for (int dy = -3; dy <= 3; ++dy)
    for (int dx = -3; dx <= 3; ++dx) {
      const int u = x + dx, v = y + dy;
      const double gx = (im(v - 1, u + 1) + 2 * im(v, u + 1) + im(v + 1, u + 1)) -
                        (im(v - 1, u - 1) + 2 * im(v, u - 1) + im(v + 1, u - 1));
      const double gy = (im(v + 1, u - 1) + 2 * im(v + 1, u) + im(v + 1, u + 1)) -
                        (im(v - 1, u - 1) + 2 * im(v - 1, u) + im(v - 1, u + 1));
      a += gx * gx;
      b += gx * gy;
      c += gy * gy;
    }
  return static_cast<float>(a * c - b * b - 0.04 * (a + c) * (a + c));
}

float orientation(const Image& im, int x, int y) {
  double m01 = 0, m10 = 0;
  for (int dy = -kPatch; dy <= kPatch; ++dy)
    for (int dx = -kPatch; dx <= kPatch; ++dx) {
      if (dx * dx + dy * dy > kPatch * kPatch) continue;
      const double v = im(y + dy, x + dx);
      m10 += dx * v;
      m01 += dy * v;
    }
  return static_cast<float>(std::atan2(m01, m10));
}

Descriptor describe(const Image& sm, int x, int y, float angle) {
  const float c = std::cos(angle), s = std::sin(angle);
  Descriptor d{};
  const auto& pat = pattern();
  for (int i = 0; i < kPairs; ++i) {
    const Pair& p = pat[static_cast<std::size_t>(i)];
    const int u1 = x + static_cast<int>(std::lround(c * p.x1 - s * p.y1));
    const int v1 = y + static_cast<int>(std::lround(s * p.x1 + c * p.y1));
    const int u2 = x + static_cast<int>(std::lround(c * p.x2 - s * p.y2));
    const int v2 = y + static_cast<int>(std::lround(s * p.x2 + c * p.y2));
    if (sm(v1, u1) < sm(v2, u2)) d[static_cast<std::size_t>(i / 64)] |= 1ULL << static_cast<unsigned>(i % 64);
  }
  return d;
}

int hamming(const Descriptor& a, const Descriptor& b) {
  int n = 0;
  for (std::size_t k = 0; k < 4; ++k) n += std::popcount(a[k] ^ b[k]);
  return n;
}

// The mean 128 / standard deviation 40 image over the valid pixels (a fused image's range is the
// fusion's).
void normalise(ConstImageView im, const Mask* valid, Image& out) {
  double s = 0, s2 = 0, n = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      if (valid != nullptr && (*valid)(y, x) == 0) continue;
      const double v = im(y, x);
      s += v;
      s2 += v * v;
      n += 1;
    }
  const double m = n > 0 ? s / n : 0, sd = n > 1 ? std::sqrt(std::max(1e-12, s2 / n - m * m)) : 1;
  out = Image(im.width, im.height);
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x)
      out(y, x) = static_cast<float>(std::clamp(128 + 40 * (static_cast<double>(im(y, x)) - m) / sd, 0.0, 255.0));
}

}  // namespace

Status KeypointDetector::detect(ConstImageView im, const Mask* valid, KeypointSet& out) {
  out.points.clear();
  out.descriptors.clear();
  if (im.width < cfg_.min_side || im.height < cfg_.min_side)
    return bad_input("keypoints: image below the minimum side");
  pyr_.resize(1);
  mask_.resize(1);
  normalise(im, valid, pyr_[0]);
  mask_[0] = valid != nullptr ? *valid : Mask(im.width, im.height, 1);
  for (int l = 1; l < cfg_.levels; ++l) {
    const Image& prev = pyr_.back();
    if (std::lround(std::min(prev.width(), prev.height()) / cfg_.scale_factor) < cfg_.min_side) break;
    Image next;
    Mask nm;
    downsample(prev, mask_.back(), cfg_.scale_factor, tmp_, next, nm);
    pyr_.push_back(std::move(next));
    mask_.push_back(std::move(nm));
  }
  smooth_.resize(pyr_.size());
  std::vector<Keypoint> level;
  for (std::size_t l = 0; l < pyr_.size(); ++l) {
    const Image& p = pyr_[l];
    const Mask& m = mask_[l];
    smooth5(p, tmp_, smooth_[l]);
    const float scale = static_cast<float>(std::pow(cfg_.scale_factor, static_cast<double>(l)));
    const int W = p.width(), H = p.height();
    // Corners and their response; a 3 x 3 non-maximum suppression among the corners.
    Image resp(W, H, 0.0F);
    for (int y = kMargin; y < H - kMargin; ++y)
      for (int x = kMargin; x < W - kMargin; ++x) {
        bool ok = true;
        for (int dy = -kMargin; dy <= kMargin && ok; dy += kMargin)
          for (int dx = -kMargin; dx <= kMargin && ok; dx += kMargin) ok = m(y + dy, x + dx) != 0;
        if (ok && m(y, x) != 0 && fast9(p, x, y, static_cast<float>(cfg_.fast_threshold)))
          resp(y, x) = std::max(1e-6F, harris(p, x, y));
      }
    level.clear();
    for (int y = kMargin; y < H - kMargin; ++y)
      for (int x = kMargin; x < W - kMargin; ++x) {
        const float r = resp(y, x);
        if (r <= 0) continue;
        bool peak = true;
        for (int dy = -1; dy <= 1 && peak; ++dy)
          for (int dx = -1; dx <= 1 && peak; ++dx)
            if ((dx != 0 || dy != 0) &&
                (resp(y + dy, x + dx) > r || (resp(y + dy, x + dx) == r && (dy < 0 || (dy == 0 && dx < 0)))))
              peak = false;
        if (peak) level.push_back({static_cast<float>(x), static_cast<float>(y), 0, r, static_cast<int>(l), scale});
      }
    const std::size_t keep = std::min(level.size(), static_cast<std::size_t>(cfg_.per_level));
    std::partial_sort(level.begin(), level.begin() + static_cast<std::ptrdiff_t>(keep), level.end(),
                      [](const Keypoint& a, const Keypoint& b) {
                        return a.response > b.response ||
                               (a.response == b.response && (a.y < b.y || (a.y == b.y && a.x < b.x)));
                      });
    for (std::size_t k = 0; k < keep; ++k) {
      Keypoint kp = level[k];
      const int x = static_cast<int>(kp.x), y = static_cast<int>(kp.y);
      kp.angle = orientation(p, x, y);
      out.descriptors.push_back(describe(smooth_[l], x, y, kp.angle));
      // Level pixel centres to level-0 pixel coordinates.
      kp.x = (kp.x + 0.5F) * scale - 0.5F;
      kp.y = (kp.y + 0.5F) * scale - 0.5F;
      out.points.push_back(kp);
    }
  }
  return ok_status();
}

void match_keypoints(const KeypointSet& ref, const KeypointSet& cur, const KeypointConfig& cfg,
                     std::vector<KeypointMatch>& out) {
  out.clear();
  const std::size_t nr = ref.descriptors.size(), nc = cur.descriptors.size();
  if (nr < 2 || nc < 2) return;
  std::vector<int> best_of_ref(nr, -1), best_d_ref(nr, 1 << 20);
  for (std::size_t r = 0; r < nr; ++r)
    for (std::size_t c = 0; c < nc; ++c) {
      const int d = hamming(ref.descriptors[r], cur.descriptors[c]);
      if (d < best_d_ref[r]) {
        best_d_ref[r] = d;
        best_of_ref[r] = static_cast<int>(c);
      }
    }
  for (std::size_t c = 0; c < nc; ++c) {
    int b1 = 1 << 20, b2 = 1 << 20, i1 = -1;
    for (std::size_t r = 0; r < nr; ++r) {
      const int d = hamming(ref.descriptors[r], cur.descriptors[c]);
      if (d < b1) {
        b2 = b1;
        b1 = d;
        i1 = static_cast<int>(r);
      } else if (d < b2) {
        b2 = d;
      }
    }
    if (i1 < 0 || b1 > cfg.max_hamming || b1 > cfg.ratio * b2) continue;
    if (best_of_ref[static_cast<std::size_t>(i1)] != static_cast<int>(c)) continue;  // mutual
    out.push_back({i1, static_cast<int>(c), b1});
  }
}

bool homography_dlt(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& dst,
                    Eigen::Matrix3d& H) {
  const std::size_t n = src.size();
  if (n < 4 || dst.size() != n) return false;
  auto normaliser = [](const std::vector<Eigen::Vector2d>& p) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& q : p) c += q;
    c /= static_cast<double>(p.size());
    double d = 0;
    for (const auto& q : p) d += (q - c).norm();
    d /= static_cast<double>(p.size());
    const double s = d > 1e-12 ? std::sqrt(2.0) / d : 1.0;
    Eigen::Matrix3d T;
    T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
    return T;
  };
  const Eigen::Matrix3d Ts = normaliser(src), Td = normaliser(dst);
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = Ts * src[i].homogeneous(), b = Td * dst[i].homogeneous();
    Eigen::Matrix<double, 2, 9> A;
    A << 0, 0, 0, -a.x(), -a.y(), -1, b.y() * a.x(), b.y() * a.y(), b.y(), a.x(), a.y(), 1, 0, 0, 0, -b.x() * a.x(),
        -b.x() * a.y(), -b.x();
    AtA += A.transpose() * A;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(AtA);
  if (es.info() != Eigen::Success) return false;
  // A second null direction: the points do not fix a homography (collinear, repeated).
  if (!(es.eigenvalues()(1) > 1e-10 * std::max(1.0, es.eigenvalues()(8)))) return false;
  const Eigen::Matrix<double, 9, 1> h = es.eigenvectors().col(0);
  Eigen::Matrix3d Hn;
  Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  H = Td.inverse() * Hn * Ts;
  if (!H.allFinite() || std::abs(H(2, 2)) < 1e-12) return false;
  H /= H(2, 2);
  return std::abs(H.determinant()) > 1e-12;
}

HomographyEstimate estimate_homography(const KeypointSet& ref, const KeypointSet& cur,
                                       const std::vector<KeypointMatch>& matches, const KeypointConfig& cfg) {
  HomographyEstimate out;
  out.matches = static_cast<int>(matches.size());
  const std::size_t n = matches.size();
  if (static_cast<int>(n) < std::max(4, cfg.min_inliers)) return out;
  std::vector<Eigen::Vector2d> src(n), dst(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Keypoint& a = ref.points[static_cast<std::size_t>(matches[i].ref)];
    const Keypoint& b = cur.points[static_cast<std::size_t>(matches[i].cur)];
    src[i] = {a.x, a.y};
    dst[i] = {b.x, b.y};
  }
  const double t2 = cfg.inlier_px * cfg.inlier_px;
  auto inliers_of = [&](const Eigen::Matrix3d& H, std::vector<std::size_t>* idx) {
    int k = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = H * src[i].homogeneous();
      if (!(p.z() > 1e-9)) continue;  // behind: not a view of the plane
      if ((p.hnormalized() - dst[i]).squaredNorm() <= t2) {
        ++k;
        if (idx) idx->push_back(i);
      }
    }
    return k;
  };
  Xorshift g(0x52414E534143ULL + n);
  int best = 0;
  Eigen::Matrix3d bestH = Eigen::Matrix3d::Identity();
  int iters = cfg.ransac_iterations;
  std::vector<Eigen::Vector2d> s4(4), d4(4);
  for (int it = 0; it < iters; ++it) {
    std::size_t pick[4];
    for (int k = 0; k < 4; ++k) {
      bool dup = true;
      while (dup) {
        pick[k] = static_cast<std::size_t>(g.next() % n);
        dup = false;
        for (int j = 0; j < k; ++j) dup = dup || pick[j] == pick[k];
      }
      s4[static_cast<std::size_t>(k)] = src[pick[k]];
      d4[static_cast<std::size_t>(k)] = dst[pick[k]];
    }
    // Three of four points nearly collinear in either view: no homography from them.
    bool degenerate = false;
    for (const auto* pts : {&s4, &d4})
      for (int a = 0; a < 4 && !degenerate; ++a) {
        const Eigen::Vector2d& p = (*pts)[static_cast<std::size_t>(a)];
        const Eigen::Vector2d& q = (*pts)[static_cast<std::size_t>((a + 1) % 4)];
        const Eigen::Vector2d& r = (*pts)[static_cast<std::size_t>((a + 2) % 4)];
        const Eigen::Vector2d u = q - p, v = r - p;
        degenerate = std::abs(u.x() * v.y() - u.y() * v.x()) < 4.0;
      }
    Eigen::Matrix3d H;
    if (degenerate || !homography_dlt(s4, d4, H)) continue;
    const int k = inliers_of(H, nullptr);
    if (k > best) {
      best = k;
      bestH = H;
      const double w = static_cast<double>(k) / static_cast<double>(n);
      const double denom = std::log(std::max(1e-12, 1 - w * w * w * w));
      if (denom < 0) iters = std::min(cfg.ransac_iterations, static_cast<int>(std::ceil(std::log(1e-3) / denom)) + 1);
    }
  }
  if (best < cfg.min_inliers) return out;
  // Refit to the inliers, twice (the set may grow).
  Eigen::Matrix3d H = bestH;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::size_t> idx;
    inliers_of(H, &idx);
    std::vector<Eigen::Vector2d> si, di;
    for (const std::size_t i : idx) {
      si.push_back(src[i]);
      di.push_back(dst[i]);
    }
    Eigen::Matrix3d Hr;
    if (!homography_dlt(si, di, Hr)) break;
    H = Hr;
  }
  out.inliers = inliers_of(H, nullptr);
  out.H = H;
  out.ok = out.inliers >= cfg.min_inliers;
  return out;
}

}  // namespace msvs
