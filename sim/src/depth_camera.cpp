#include "racer/sim/depth_camera.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "depth_noise.h"

namespace racer::sim {
namespace {

constexpr double kMiss = -1.0;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Smallest root of a s^2 + b s + c = 0 in (s_min, s_max), or kMiss. Uses the cancellation-free
/// form of the quadratic formula (Numerical Recipes §5.6).
double firstQuadraticRoot(double a, double b, double c, double s_min, double s_max) {
  if (!(std::abs(a) > 0.0)) return kMiss;
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return kMiss;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r0 = q / a;
  double r1 = q != 0.0 ? c / q : r0;
  if (r0 > r1) std::swap(r0, r1);
  if (r0 > s_min && r0 < s_max) return r0;
  if (r1 > s_min && r1 < s_max) return r1;
  return kMiss;
}

using detail::kNormalTableBits;
using detail::kNormalTableSize;
using detail::normalTable;
using detail::splitmix64;

struct Bounds {
  int u0, u1, v0, v1;  // inclusive pixel range
};

/// Conservative pixel rectangle of a world-frame bounding sphere: x/z and y/z are monotone in
/// each coordinate when z > 0, so the corners of the sphere's camera-frame bounding box bound
/// its projection. A sphere reaching behind the image plane covers the whole image.
Bounds projectSphere(const core::PinholeCamera& cam, const Eigen::Isometry3d& camera_T_world,
                     const Eigen::Vector3d& center_world, double radius) {
  const Eigen::Vector3d c = camera_T_world * center_world;
  Bounds b{0, cam.width - 1, 0, cam.height - 1};
  if (c.z() - radius <= 1e-3) {
    if (c.z() + radius <= 0.0) return Bounds{1, 0, 1, 0};  // fully behind: empty
    return b;
  }
  double xmin = kInf, xmax = -kInf, ymin = kInf, ymax = -kInf;
  for (double z : {c.z() - radius, c.z() + radius}) {
    for (double x : {c.x() - radius, c.x() + radius}) {
      xmin = std::min(xmin, x / z);
      xmax = std::max(xmax, x / z);
    }
    for (double y : {c.y() - radius, c.y() + radius}) {
      ymin = std::min(ymin, y / z);
      ymax = std::max(ymax, y / z);
    }
  }
  auto clampi = [](double x, int lo, int hi) {
    return static_cast<int>(std::max<double>(lo, std::min<double>(hi, x)));
  };
  b.u0 = clampi(std::floor(cam.cx + cam.fx * xmin) - 1, 0, cam.width);
  b.u1 = clampi(std::ceil(cam.cx + cam.fx * xmax) + 1, -1, cam.width - 1);
  b.v0 = clampi(std::floor(cam.cy + cam.fy * ymin) - 1, 0, cam.height);
  b.v1 = clampi(std::ceil(cam.cy + cam.fy * ymax) + 1, -1, cam.height - 1);
  return b;
}

/// Pixel rectangle of an oriented box (centre, half-axis vectors as columns): the convex hull
/// of its 8 projected corners bounds the projection of anything inside it. A box reaching
/// behind the image plane falls back to the bounding-sphere rule.
Bounds projectBox(const core::PinholeCamera& cam, const Eigen::Isometry3d& camera_T_world,
                  const Eigen::Vector3d& center_world, const Eigen::Matrix3d& half_axes_world) {
  const Eigen::Vector3d c = camera_T_world * center_world;
  const Eigen::Matrix3d A = camera_T_world.linear() * half_axes_world;
  double xmin = kInf, xmax = -kInf, ymin = kInf, ymax = -kInf;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d p = c + ((k & 1) ? 1.0 : -1.0) * A.col(0) +
                              ((k & 2) ? 1.0 : -1.0) * A.col(1) + ((k & 4) ? 1.0 : -1.0) * A.col(2);
    if (p.z() <= 1e-3) {
      const double radius = A.col(0).norm() + A.col(1).norm() + A.col(2).norm();
      return projectSphere(cam, camera_T_world, center_world, radius);
    }
    xmin = std::min(xmin, p.x() / p.z());
    xmax = std::max(xmax, p.x() / p.z());
    ymin = std::min(ymin, p.y() / p.z());
    ymax = std::max(ymax, p.y() / p.z());
  }
  auto clampi = [](double x, int lo, int hi) {
    return static_cast<int>(std::max<double>(lo, std::min<double>(hi, x)));
  };
  Bounds b;
  b.u0 = clampi(std::floor(cam.cx + cam.fx * xmin) - 1, 0, cam.width);
  b.u1 = clampi(std::ceil(cam.cx + cam.fx * xmax) + 1, -1, cam.width - 1);
  b.v0 = clampi(std::floor(cam.cy + cam.fy * ymin) - 1, 0, cam.height);
  b.v1 = clampi(std::ceil(cam.cy + cam.fy * ymax) + 1, -1, cam.height - 1);
  return b;
}

/// Half-axis matrix of the box around a torus / cylinder with unit `axis`.
Eigen::Matrix3d axisBox(const Eigen::Vector3d& axis, double half_along, double half_across) {
  Eigen::Vector3d t = axis.unitOrthogonal();
  Eigen::Matrix3d m;
  m.col(0) = half_along * axis;
  m.col(1) = half_across * t;
  m.col(2) = half_across * axis.cross(t);
  return m;
}

enum class Kind { kTorus, kBox, kEllipsoid, kCylinder, kSphere };
struct Item {
  Kind kind;
  int index;
  int label;
  Bounds bounds;
};

}  // namespace

std::vector<std::uint16_t> toUint16(const DepthImage& image, double depth_scale) {
  std::vector<std::uint16_t> out(image.depth.size(), 0);
  for (std::size_t i = 0; i < image.depth.size(); ++i) {
    const double z = image.depth[i];
    if (!(z > 0.0) || !std::isfinite(z)) continue;
    out[i] = static_cast<std::uint16_t>(std::min(65535.0, std::round(z * depth_scale)));
  }
  return out;
}

bool RenderOptions::isValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!std::isfinite(noise_k) || noise_k < 0.0) return fail("noise_k: must be >= 0");
  if (!(dropout_probability >= 0.0 && dropout_probability < 1.0))
    return fail("dropout_probability: must be in [0, 1)");
  if (threads < 1 || threads > 64) return fail("threads: must be in 1..64");
  return true;
}

Eigen::Isometry3d worldTCamera(const Eigen::Isometry3d& world_T_body,
                               const core::PinholeCamera& camera) {
  return world_T_body * camera.body_T_camera;
}

Eigen::Isometry3d lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();                     // forward
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                                      // down
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  world_T_camera.linear().col(0) = x;
  world_T_camera.linear().col(1) = y;
  world_T_camera.linear().col(2) = z;
  world_T_camera.translation() = eye;
  return world_T_camera;
}

double intersectSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                       const SpherePrimitive& sphere, double s_min, double s_max) {
  const Eigen::Vector3d q = o - sphere.center;
  return firstQuadraticRoot(d.squaredNorm(), 2.0 * q.dot(d),
                            q.squaredNorm() - sphere.radius * sphere.radius, s_min, s_max);
}

double intersectEllipsoid(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                          const EllipsoidPrimitive& e, double s_min, double s_max) {
  // Affine map to the unit sphere: x' = diag(1/a) R^T (x - c); the ray parameter is unchanged.
  const Eigen::Vector3d inv = e.semi_axes.cwiseInverse();
  const Eigen::Vector3d q = (e.rotation.transpose() * (o - e.center)).cwiseProduct(inv);
  const Eigen::Vector3d dd = (e.rotation.transpose() * d).cwiseProduct(inv);
  return firstQuadraticRoot(dd.squaredNorm(), 2.0 * q.dot(dd), q.squaredNorm() - 1.0, s_min, s_max);
}

double intersectBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const BoxPrimitive& box,
                    double s_min, double s_max) {
  // Slab method (Kay & Kajiya 1986) in the box frame.
  const Eigen::Vector3d q = box.rotation.transpose() * (o - box.center);
  const Eigen::Vector3d dd = box.rotation.transpose() * d;
  double t0 = -kInf, t1 = kInf;
  for (int i = 0; i < 3; ++i) {
    const double h = box.half_extent[i];
    if (std::abs(dd[i]) < 1e-15) {
      if (std::abs(q[i]) > h) return kMiss;
      continue;
    }
    double a = (-h - q[i]) / dd[i], b = (h - q[i]) / dd[i];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return kMiss;
  }
  if (t0 > s_min && t0 < s_max) return t0;
  if (t1 > s_min && t1 < s_max) return t1;  // origin inside the box
  return kMiss;
}

double intersectCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                         const CylinderPrimitive& cyl, double s_min, double s_max) {
  const Eigen::Vector3d& a = cyl.axis;
  const Eigen::Vector3d q = o - cyl.base;
  const double qa = q.dot(a), da = d.dot(a);
  const Eigen::Vector3d qp = q - qa * a, dp = d - da * a;
  double best = kInf;
  // Lateral surface |qp + s dp| = r, valid where the axial coordinate is within [0, h].
  const double A = dp.squaredNorm();
  if (A > 1e-18) {
    const double B = 2.0 * qp.dot(dp), C = qp.squaredNorm() - cyl.radius * cyl.radius;
    const double disc = B * B - 4.0 * A * C;
    if (disc >= 0.0) {
      const double sq = std::sqrt(disc);
      for (double s : {(-B - sq) / (2.0 * A), (-B + sq) / (2.0 * A)}) {
        const double axial = qa + s * da;
        if (s > s_min && s < s_max && axial >= 0.0 && axial <= cyl.height) best = std::min(best, s);
      }
    }
  }
  // End caps.
  if (std::abs(da) > 1e-15) {
    for (double level : {0.0, cyl.height}) {
      const double s = (level - qa) / da;
      if (s > s_min && s < s_max && (qp + s * dp).squaredNorm() <= cyl.radius * cyl.radius)
        best = std::min(best, s);
    }
  }
  return std::isfinite(best) ? best : kMiss;
}

double intersectTorus(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                      const TorusPrimitive& torus, double s_min, double s_max) {
  // Work with a unit direction (metric ray length lambda = s |d|) in the torus frame.
  const double len = d.norm();
  if (!(len > 0.0)) return kMiss;
  const Eigen::Vector3d dn = d / len;
  const Eigen::Vector3d& axis = torus.axis;
  const double R = torus.major_radius, r = torus.minor_radius;
  const Eigen::Vector3d q = o - torus.center;
  const double qa = q.dot(axis), da = dn.dot(axis);
  const Eigen::Vector3d qp = q - qa * axis, dp = dn - da * axis;

  // Cull 1: bounding sphere of radius R + r.
  const double bq = q.dot(dn), cq = q.squaredNorm() - (R + r) * (R + r);
  const double disc = bq * bq - cq;
  if (disc < 0.0) return kMiss;
  const double sq = std::sqrt(disc);
  double lo = std::max(-bq - sq, s_min * len), hi = std::min(-bq + sq, s_max * len);
  // Cull 2: the slab |axial| <= r that contains the torus.
  if (std::abs(da) < 1e-15) {
    if (std::abs(qa) > r) return kMiss;
  } else {
    double a = (-r - qa) / da, b = (r - qa) / da;
    if (a > b) std::swap(a, b);
    lo = std::max(lo, a);
    hi = std::min(hi, b);
  }
  if (lo >= hi) return kMiss;
  // Cull 3: radial distance rho(lambda)^2 = |qp + lambda dp|^2 (convex) must meet
  // [R - r, R + r] somewhere on [lo, hi].
  auto rho2 = [&](double l) { return (qp + l * dp).squaredNorm(); };
  const double dpp = dp.squaredNorm();
  const double l_vertex = dpp > 1e-18 ? std::clamp(-qp.dot(dp) / dpp, lo, hi) : lo;
  const double rho2_min = rho2(l_vertex), rho2_max = std::max(rho2(lo), rho2(hi));
  if (rho2_max < (R - r) * (R - r) || rho2_min > (R + r) * (R + r)) return kMiss;

  // Sphere tracing with the exact Euclidean distance of the torus,
  // f(p) = sqrt((rho - R)^2 + axial^2) - r (Hart 1996): steps never pass the first surface.
  auto sdf = [&](double l) {
    const double axial = qa + l * da;
    const double rho = std::sqrt(rho2(l));
    return std::sqrt((rho - R) * (rho - R) + axial * axial) - r;
  };
  const double hi_limit = hi + r;
  double lambda = lo;
  bool hit = false;
  for (int it = 0; it < 128; ++it) {
    const double f = sdf(lambda);
    if (f < 1e-4) {
      hit = true;
      break;
    }
    lambda += f;
    if (lambda > hi) return kMiss;
  }
  if (!hit) return kMiss;
  // Refine to the exact crossing: bracket the sign change of the implicit distance along the
  // ray (steps doubling from the remaining distance, so the thin tube is not jumped over),
  // then Illinois regula falsi (Dowell & Jarratt 1971) to 1e-9 m. A ray that only grazes
  // within 1e-4 m of the surface keeps the traced value.
  double a_lo = lambda, f_lo = sdf(a_lo);
  if (f_lo > 0.0) {
    double step = std::max(f_lo, 1e-7), a_hi = a_lo + step, f_hi = sdf(a_hi);
    for (int k = 0; k < 24 && f_hi > 0.0 && a_hi < hi_limit; ++k) {
      a_lo = a_hi;
      f_lo = f_hi;
      step *= 2.0;
      a_hi = a_lo + step;
      f_hi = sdf(a_hi);
    }
    if (f_hi <= 0.0) {
      int side = 0;
      for (int it = 0; it < 60 && a_hi - a_lo > 1e-9; ++it) {
        const double m = (a_lo * f_hi - a_hi * f_lo) / (f_hi - f_lo);
        const double f_m = sdf(m);
        if (f_m > 0.0) {
          a_lo = m;
          f_lo = f_m;
          if (side == -1) f_hi *= 0.5;
          side = -1;
        } else {
          a_hi = m;
          f_hi = f_m;
          if (side == 1) f_lo *= 0.5;
          side = 1;
        }
      }
      lambda = a_hi;
    }
  }
  const double s = lambda / len;
  return (s > s_min && s < s_max) ? s : kMiss;
}

DepthCamera::DepthCamera(core::PinholeCamera camera, RenderOptions options)
    : camera_(std::move(camera)), options_(options) {}

DepthImage DepthCamera::render(const Scene& scene, const Eigen::Isometry3d& world_T_camera) const {
  DepthImage out;
  render(scene, world_T_camera, &out);
  return out;
}

DepthImage DepthCamera::render(const World& world, double t,
                               const Eigen::Isometry3d& world_T_camera) const {
  return render(world.scene(t), world_T_camera);
}

void DepthCamera::render(const Scene& scene, const Eigen::Isometry3d& world_T_camera,
                         DepthImage* out) const {
  const core::PinholeCamera& cam = camera_;
  const int W = cam.width, H = cam.height;
  out->width = W;
  out->height = H;
  out->depth.assign(static_cast<std::size_t>(W) * H, 0.0f);
  if (options_.write_labels)
    out->labels.assign(static_cast<std::size_t>(W) * H, 0);
  else
    out->labels.clear();

  const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
  const Eigen::Matrix3d world_R_camera = world_T_camera.linear();
  const Eigen::Vector3d o = world_T_camera.translation();

  // Cull every primitive to a pixel rectangle once per frame (projected oriented bounding box).
  std::vector<Item> items;
  auto add = [&](Kind kind, int index, const std::vector<int>& labels, const Eigen::Vector3d& c,
                 const Eigen::Matrix3d& half_axes) {
    const Bounds b = projectBox(cam, camera_T_world, c, half_axes);
    const int label = index < static_cast<int>(labels.size()) ? labels[index] : 0;
    if (b.u0 <= b.u1 && b.v0 <= b.v1) items.push_back({kind, index, label, b});
  };
  for (std::size_t i = 0; i < scene.tori.size(); ++i) {
    const TorusPrimitive& t = scene.tori[i];
    add(Kind::kTorus, int(i), scene.torus_labels, t.center,
        axisBox(t.axis.normalized(), t.minor_radius, t.major_radius + t.minor_radius));
  }
  for (std::size_t i = 0; i < scene.boxes.size(); ++i) {
    const BoxPrimitive& b = scene.boxes[i];
    add(Kind::kBox, int(i), scene.box_labels, b.center, b.rotation * b.half_extent.asDiagonal());
  }
  for (std::size_t i = 0; i < scene.ellipsoids.size(); ++i) {
    const EllipsoidPrimitive& e = scene.ellipsoids[i];
    add(Kind::kEllipsoid, int(i), scene.ellipsoid_labels, e.center,
        e.rotation * e.semi_axes.asDiagonal());
  }
  for (std::size_t i = 0; i < scene.cylinders.size(); ++i) {
    const CylinderPrimitive& c = scene.cylinders[i];
    add(Kind::kCylinder, int(i), scene.cylinder_labels, c.base + 0.5 * c.height * c.axis,
        axisBox(c.axis.normalized(), 0.5 * c.height, c.radius));
  }
  for (std::size_t i = 0; i < scene.spheres.size(); ++i)
    add(Kind::kSphere, int(i), scene.sphere_labels, scene.spheres[i].center,
        scene.spheres[i].radius * Eigen::Matrix3d::Identity());

  const double s_min = 1e-6;
  // The stereo pass needs the clean depth (edges, disparity); it adds noise and range limits.
  const bool stereo = options_.stereo_model && cam.stereo.enabled();
  const double k = stereo ? 0.0 : options_.noise_k;
  const double dropout = stereo ? 0.0 : options_.dropout_probability;
  const bool quantize = options_.quantize && !stereo;
  const double lo_range = stereo ? 0.0 : cam.min_range;
  const double hi_range = stereo ? kInf : cam.max_range;
  const double scale = cam.depth_scale;
  const std::uint64_t seed_mix = splitmix64(options_.seed * 0xD1B54A32D192ED03ull + 1);

  const std::vector<float>& normal_table = normalTable();
  std::atomic<int> next_row{0};
  auto worker = [&]() {
    std::vector<const Item*> row_items;
    row_items.reserve(items.size());
    for (int v = next_row++; v < H; v = next_row++) {
      row_items.clear();
      for (const Item& it : items)
        if (v >= it.bounds.v0 && v <= it.bounds.v1) row_items.push_back(&it);
      const double yc = (v - cam.cy) / cam.fy;
      float* row = out->depth.data() + static_cast<std::size_t>(v) * W;
      std::uint16_t* labels =
          options_.write_labels ? out->labels.data() + static_cast<std::size_t>(v) * W : nullptr;
      for (int u = 0; u < W; ++u) {
        // Direction with unit camera-z component: the ray parameter equals the z-depth.
        const Eigen::Vector3d d_camera((u - cam.cx) / cam.fx, yc, 1.0);
        const Eigen::Vector3d d = world_R_camera * d_camera;
        double best = kInf;
        int label = 0;
        if (scene.ground && o.z() > scene.ground_height && d.z() < 0.0) {
          best = (scene.ground_height - o.z()) / d.z();
          label = scene.ground_label;
        }
        for (const Item* it : row_items) {
          if (u < it->bounds.u0 || u > it->bounds.u1) continue;
          const double s_max = best;
          double s = kMiss;
          switch (it->kind) {
            case Kind::kTorus:
              s = intersectTorus(o, d, scene.tori[it->index], s_min, s_max);
              break;
            case Kind::kBox:
              s = intersectBox(o, d, scene.boxes[it->index], s_min, s_max);
              break;
            case Kind::kEllipsoid:
              s = intersectEllipsoid(o, d, scene.ellipsoids[it->index], s_min, s_max);
              break;
            case Kind::kCylinder:
              s = intersectCylinder(o, d, scene.cylinders[it->index], s_min, s_max);
              break;
            case Kind::kSphere:
              s = intersectSphere(o, d, scene.spheres[it->index], s_min, s_max);
              break;
          }
          if (s > 0.0 && s < best) {
            best = s;
            label = it->label;
          }
        }
        if (!std::isfinite(best)) continue;
        double z = best;
        if (k > 0.0 || dropout > 0.0) {
          const std::uint64_t idx = static_cast<std::uint64_t>(v) * W + u;
          const std::uint64_t h = splitmix64(seed_mix ^ idx);
          // Low 14 bits pick the normal variate, the high 50 bits decide the dropout.
          if (dropout > 0.0 && static_cast<double>(h >> kNormalTableBits) * 0x1p-50 < dropout)
            continue;
          if (k > 0.0) z += k * z * z * normal_table[h & (kNormalTableSize - 1)];
        }
        if (quantize) z = std::round(z * scale) / scale;
        if (z < lo_range || z > hi_range) continue;
        row[u] = static_cast<float>(z);
        if (labels) labels[u] = static_cast<std::uint16_t>(label);
      }
    }
  };
  const int threads = std::max(1, std::min(options_.threads, H));
  if (threads == 1)
    worker();
  else
    pool_.get(options_.threads).run(threads, [&](int) { worker(); });
  if (stereo) applyStereoModel(cam, options_.seed, options_.quantize, out);
}

}  // namespace racer::sim
