#include "kestrel/stereo_sim/renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/stereo_sim/float_bits.h"

namespace kestrel::sim {

using Eigen::Vector3d;

const char* trace_mode_name(TraceMode mode) {
  switch (mode) {
    case TraceMode::kEmbreeStream:
      return "embree_stream";
    case TraceMode::kEmbreeSingle:
      return "embree_single";
    case TraceMode::kBruteForce:
      return "naive";
  }
  return "?";
}

StereoCalibration default_sim_calibration(int width, int height, double hfov_deg) {
  StereoCalibration c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = hfov_deg > 0.0 ? 0.5 * width / std::tan(0.5 * hfov_deg * M_PI / 180.0) : 420.0 * width / 640.0;
  c.cx = 0.5 * (width - 1);
  c.cy = 0.5 * (height - 1);
  c.baseline_m = 0.23;
  c.rectified = true;
  c.fill_rectified_projections();
  return c;
}

Eigen::Matrix3d R_body_optical() {
  Eigen::Matrix3d R;
  // Columns: optical x (right) = body -y, optical y (down) = body -z, optical z = body x.
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return R;
}

namespace {


constexpr double kInf = std::numeric_limits<double>::infinity();

struct GeometryData {
  const std::vector<Primitive>* prims = nullptr;
  unsigned geom_id = RTC_INVALID_GEOMETRY_ID;
  int index_offset = 0;  ///< global primitive index of primID 0 (static first, then people)
};

void bounds_fn(const RTCBoundsFunctionArguments* args) {
  const auto* data = static_cast<const GeometryData*>(args->geometryUserPtr);
  const Eigen::AlignedBox3d b = bounds((*data->prims)[args->primID]);
  // Float bounds rounded outwards so no double-precision hit is culled.
  const double pad = 1e-5 * (1.0 + b.max().cwiseAbs().maxCoeff() + b.min().cwiseAbs().maxCoeff());
  RTCBounds* o = args->bounds_o;
  o->lower_x = static_cast<float>(b.min().x() - pad);
  o->lower_y = static_cast<float>(b.min().y() - pad);
  o->lower_z = static_cast<float>(b.min().z() - pad);
  o->upper_x = static_cast<float>(b.max().x() + pad);
  o->upper_y = static_cast<float>(b.max().y() + pad);
  o->upper_z = static_cast<float>(b.max().z() + pad);
}

/// Intersect context extended with per-ray result slots (indexed by RTCRay::id): the
/// callback keeps the double-precision hit, so no second intersection is needed.
struct TraceContext {
  RTCIntersectContext context;  // must be first: Embree hands back this pointer
  SurfaceHit* hits = nullptr;
  const Primitive** prims = nullptr;
  int* index = nullptr;  ///< global index of the current nearest primitive (INT_MAX: none/ground)
};

/// Nearest-hit rule shared by all trace modes: smaller t wins; an exact tie goes to the
/// lower global primitive index (the ground counts as last), so BVH order cannot matter.
bool closer(const Primitive& prim, int index, const Vector3d& o, const Vector3d& d, double t_min, double best_t,
            int best_index, SurfaceHit* hit) {
  if (!intersect(prim, o, d, t_min, next_up(best_t), hit)) return false;
  return hit->t < best_t || index < best_index;
}

void intersect_fn(const RTCIntersectFunctionNArguments* args) {
  const auto* data = static_cast<const GeometryData*>(args->geometryUserPtr);
  const auto* trace = reinterpret_cast<const TraceContext*>(args->context);
  const Primitive& prim = (*data->prims)[args->primID];
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, args->N);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, args->N);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] == 0) continue;
    const Vector3d o(RTCRayN_org_x(ray, args->N, i), RTCRayN_org_y(ray, args->N, i), RTCRayN_org_z(ray, args->N, i));
    const Vector3d d(RTCRayN_dir_x(ray, args->N, i), RTCRayN_dir_y(ray, args->N, i), RTCRayN_dir_z(ray, args->N, i));
    const unsigned id = RTCRayN_id(ray, args->N, i);
    SurfaceHit h;
    // The exact (double) nearest hit so far bounds the search; Embree's float tfar is
    // kept rounded up so it never culls a candidate the double test would accept.
    const int index = data->index_offset + static_cast<int>(args->primID);
    if (!closer(prim, index, o, d, RTCRayN_tnear(ray, args->N, i), trace->hits[id].t, trace->index[id], &h)) continue;
    float tf = static_cast<float>(h.t);
    if (static_cast<double>(tf) < h.t) tf = next_up(tf);
    RTCRayN_tfar(ray, args->N, i) = tf;
    RTCHitN_Ng_x(hit, args->N, i) = static_cast<float>(h.normal_map.x());
    RTCHitN_Ng_y(hit, args->N, i) = static_cast<float>(h.normal_map.y());
    RTCHitN_Ng_z(hit, args->N, i) = static_cast<float>(h.normal_map.z());
    RTCHitN_u(hit, args->N, i) = 0.0f;
    RTCHitN_v(hit, args->N, i) = 0.0f;
    RTCHitN_primID(hit, args->N, i) = args->primID;
    RTCHitN_geomID(hit, args->N, i) = data->geom_id;
    RTCHitN_instID(hit, args->N, i, 0) = args->context->instID[0];
    trace->hits[id] = h;
    trace->prims[id] = &prim;
    trace->index[id] = index;
  }
}

/// Counter-based standard normal sample: independent of thread scheduling.
double gaussian(uint64_t seed, uint32_t camera, uint32_t pixel) {
  const uint32_t base = hash_combine(hash_combine(static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)),
                                     camera);
  const uint32_t a = hash_combine(base, pixel * 2U);
  const uint32_t b = hash_combine(base, pixel * 2U + 1U);
  const double u1 = (a + 1.0) / 4294967297.0;
  const double u2 = b / 4294967296.0;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

/// Round half up and clamp to [0, 255] (cheaper than lround; NaN cannot occur here).
uint8_t quantise(double value) { return static_cast<uint8_t>(std::clamp(value, 0.0, 255.0) + 0.5); }

}  // namespace

struct StereoRenderer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Primitive> static_prims;
  std::vector<Primitive> dynamic_prims;
  GeometryData static_data, dynamic_data;
  RTCGeometry dynamic_geom = nullptr;
  double time = std::numeric_limits<double>::quiet_NaN();

  void check(const char* what) const {
    const RTCError err = rtcGetDeviceError(device);
    if (err != RTC_ERROR_NONE) throw std::runtime_error(std::string("Embree error ") + std::to_string(err) + " in " + what);
  }

  RTCGeometry add_geometry(GeometryData* data, const std::vector<Primitive>* prims, int index_offset) {
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(g, static_cast<unsigned>(prims->size()));
    data->prims = prims;
    data->index_offset = index_offset;
    rtcSetGeometryUserData(g, data);
    rtcSetGeometryBoundsFunction(g, bounds_fn, nullptr);
    rtcSetGeometryIntersectFunction(g, intersect_fn);
    rtcCommitGeometry(g);
    data->geom_id = rtcAttachGeometry(scene, g);
    check("attach geometry");
    return g;
  }

  ~Impl() {
    if (dynamic_geom) rtcReleaseGeometry(dynamic_geom);
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

StereoRenderer::StereoRenderer(const World& world, const StereoCalibration& calib, RenderOptions options)
    : world_(world), calib_(calib), options_(options), impl_(std::make_unique<Impl>()) {
  if (calib_.width <= 0 || calib_.height <= 0 || !(calib_.fx > 0) || !(calib_.fy > 0) || !(calib_.baseline_m > 0))
    throw InputError("<calibration>", "fx/fy/baseline/size", "must be positive");
  Impl& im = *impl_;
  im.device = rtcNewDevice("threads=1");
  if (!im.device) throw std::runtime_error("Embree: cannot create device");
  im.scene = rtcNewScene(im.device);
  rtcSetSceneBuildQuality(im.scene, RTC_BUILD_QUALITY_MEDIUM);
  im.static_prims = world.static_primitives();
  im.dynamic_prims = world.dynamic_primitives(0.0);
  if (!im.static_prims.empty()) rtcReleaseGeometry(im.add_geometry(&im.static_data, &im.static_prims, 0));
  if (!im.dynamic_prims.empty()) im.dynamic_geom = im.add_geometry(&im.dynamic_data, &im.dynamic_prims, static_cast<int>(im.static_prims.size()));
  rtcCommitScene(im.scene);
  im.time = 0.0;
  im.check("commit scene");
}

StereoRenderer::~StereoRenderer() = default;

int StereoRenderer::embree_native_width() const {
  if (rtcGetDeviceProperty(impl_->device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED)) return 16;
  if (rtcGetDeviceProperty(impl_->device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED)) return 8;
  if (rtcGetDeviceProperty(impl_->device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED)) return 4;
  return 1;
}

void StereoRenderer::pixel_ray(const Eigen::Isometry3d& T, double u, double v, Vector3d* origin, Vector3d* dir) const {
  *origin = T.translation();
  *dir = T.linear() * (R_body_optical() * Vector3d((u - calib_.cx) / calib_.fx, (v - calib_.cy) / calib_.fy, 1.0));
}

bool StereoRenderer::project(const Eigen::Isometry3d& T, const Vector3d& p_map, Eigen::Vector2d* uv_left,
                             Eigen::Vector2d* uv_right, double* depth) const {
  const Vector3d p = R_body_optical().transpose() * (T.inverse() * p_map);
  if (p.z() <= 0.0) return false;
  const Eigen::Vector2d left(calib_.fx * p.x() / p.z() + calib_.cx, calib_.fy * p.y() / p.z() + calib_.cy);
  if (uv_left) *uv_left = left;
  if (uv_right) *uv_right = left - Eigen::Vector2d(calib_.fx * calib_.baseline_m / p.z(), 0.0);
  if (depth) *depth = p.z();
  return true;
}

StereoFrame StereoRenderer::render(const Eigen::Isometry3d& T_map_camera, double t) {
  if (!T_map_camera.matrix().allFinite() || !std::isfinite(t))
    throw InputError("<pose>", "T_map_camera/t", "pose and time must be finite");
  Impl& im = *impl_;
  if (im.dynamic_geom && t != im.time) {
    im.dynamic_prims = world_.dynamic_primitives(t);
    rtcCommitGeometry(im.dynamic_geom);
    rtcCommitScene(im.scene);
    im.check("update people");
  }
  im.time = t;
  std::vector<Primitive> all_prims;  // brute-force baseline only
  if (options_.mode == TraceMode::kBruteForce) {
    all_prims = im.static_prims;
    all_prims.insert(all_prims.end(), im.dynamic_prims.begin(), im.dynamic_prims.end());
  }

  const int W = calib_.width, H = calib_.height;
  StereoFrame frame;
  frame.t = t;
  frame.T_map_camera = T_map_camera;
  frame.left.create(H, W, CV_8UC1);
  frame.depth.create(H, W, CV_32FC1);
  if (options_.render_right) frame.right.create(H, W, CV_8UC1);
  if (options_.rgb) {
    frame.left_rgb.create(H, W, CV_8UC3);
    if (options_.render_right) frame.right_rgb.create(H, W, CV_8UC3);
  }
  const Eigen::Matrix3d R_map_opt = T_map_camera.linear() * R_body_optical();
  const Vector3d origin_left = T_map_camera.translation();
  const Vector3d origin_right = origin_left + R_map_opt.col(0) * calib_.baseline_m;
  const Lighting& light = world_.lighting();
  const int ground_mat = world_.ground_material();
  const double ground_h = world_.ground_height();
  const auto& textures = world_.textures();
  const auto& materials = world_.materials();
  static const Primitive ground_marker{};  // hit_prims entry meaning "the ground plane"

  // Ray of pixel (u, row): origin and direction rounded to float once, and that exact
  // ray is used by every trace mode (so Embree and the naive baseline agree bit for bit).
  const Vector3d d_du = R_map_opt.col(0) / calib_.fx;
  const double inv_fx = 1.0 / calib_.fx;
  const auto shade_row = [&](int row, int cam, std::vector<RTCRayHit>& rays, std::vector<SurfaceHit>& hits,
                             std::vector<const Primitive*>& hit_prims, std::vector<int>& hit_index,
                             std::vector<double>& limit) {
    const Vector3d& o_exact = cam == 0 ? origin_left : origin_right;
    const Eigen::Vector3f of = o_exact.cast<float>();
    const Vector3d o = of.cast<double>();
    const Vector3d d_row = R_map_opt * Vector3d(-calib_.cx / calib_.fx, (row - calib_.cy) / calib_.fy, 1.0);
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3f df = (d_row + u * d_du).cast<float>();
      const Vector3d d = df.cast<double>();
      double tl = options_.max_range / d.norm();
      hit_prims[u] = nullptr;
      if (ground_mat >= 0 && d.z() < 0.0) {
        const double tg = (ground_h - o.z()) / d.z();
        if (tg <= tl) {
          tl = tg;
          hit_prims[u] = &ground_marker;
        }
      }
      if (tl < 0.0) tl = 0.0;  // camera below the ground: sees only ground
      limit[u] = tl;
      hits[u].t = tl;
      hit_index[u] = std::numeric_limits<int>::max();
      RTCRayHit& r = rays[u];
      r.ray.org_x = of.x();
      r.ray.org_y = of.y();
      r.ray.org_z = of.z();
      r.ray.dir_x = df.x();
      r.ray.dir_y = df.y();
      r.ray.dir_z = df.z();
      r.ray.tnear = 0.0f;
      // Embree culls in float; the callbacks test the double t against the exact limit.
      r.ray.tfar = static_cast<float>(tl);
      if (static_cast<double>(r.ray.tfar) < tl) r.ray.tfar = next_up(r.ray.tfar);
      r.ray.mask = 0xffffffffU;
      r.ray.id = static_cast<unsigned>(u);
      r.ray.flags = 0;
      r.ray.time = 0.0f;
      r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      r.hit.primID = RTC_INVALID_GEOMETRY_ID;
      r.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    }
    TraceContext trace;
    trace.hits = hits.data();
    trace.prims = hit_prims.data();
    trace.index = hit_index.data();
    rtcInitIntersectContext(&trace.context);
    if (options_.mode == TraceMode::kEmbreeStream) {
      trace.context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
      rtcIntersect1M(im.scene, &trace.context, rays.data(), static_cast<unsigned>(W), sizeof(RTCRayHit));
    } else if (options_.mode == TraceMode::kEmbreeSingle) {
      for (int u = 0; u < W; ++u) rtcIntersect1(im.scene, &trace.context, &rays[u]);
    } else {
      for (int u = 0; u < W; ++u) {
        const Vector3d d(rays[u].ray.dir_x, rays[u].ray.dir_y, rays[u].ray.dir_z);
        SurfaceHit h;
        for (size_t k = 0; k < all_prims.size(); ++k)
          if (closer(all_prims[k], static_cast<int>(k), o, d, 0.0, hits[u].t, hit_index[u], &h)) {
            hits[u] = h;
            hit_prims[u] = &all_prims[k];
            hit_index[u] = static_cast<int>(k);
          }
      }
    }
    uint8_t* gray = (cam == 0 ? frame.left : frame.right).ptr<uint8_t>(row);
    uint8_t* rgb = options_.rgb ? (cam == 0 ? frame.left_rgb : frame.right_rgb).ptr<uint8_t>(row) : nullptr;
    float* depth = cam == 0 ? frame.depth.ptr<float>(row) : nullptr;
    for (int u = 0; u < W; ++u) {
      const Vector3d d(rays[u].ray.dir_x, rays[u].ray.dir_y, rays[u].ray.dir_z);
      const Primitive* prim = hit_prims[u];
      double intensity;
      Vector3d color(1, 1, 1);
      if (prim) {
        const bool ground = prim == &ground_marker;
        const double t_hit = ground ? limit[u] : hits[u].t;
        Vector3d n;
        Eigen::Vector2d uv;
        int mat;
        if (!ground) {
          n = hits[u].normal_map;
          mat = prim->material;
          const Material& m = materials[mat];
          uv = hits[u].uv + Eigen::Vector2d((prim->texture_seed & 0xffffU) / 65536.0 * m.tile_m,
                                            (prim->texture_seed >> 16) / 65536.0 * m.tile_m);
        } else {
          n = Vector3d::UnitZ();
          mat = ground_mat;
          uv = (o + t_hit * d).head<2>();
        }
        if (n.dot(d) > 0.0) n = -n;  // two-sided
        // Texture filter footprint as seen from the LEFT camera for both images, so a
        // surface point has the same intensity in the left and the right view.
        const Vector3d from_left = (o + t_hit * d) - origin_left;
        const double dist_left = from_left.norm();
        const double along_normal = std::abs(n.dot(from_left));  // dist_left * cos(incidence)
        // Isotropic mip level from the geometric mean of the footprint along and across
        // the slant (1 and 1/cos pixels): sharp grazing ground without heavy aliasing.
        // dist / sqrt(cos) = sqrt(dist^3 / along_normal), cos clamped at 0.05: one division.
        const double footprint =
            inv_fx * (along_normal >= 0.05 * dist_left
                          ? (dist_left > 0 ? std::sqrt(dist_left * dist_left * dist_left / along_normal) : 0.0)
                          : dist_left * (1.0 / std::sqrt(0.05)));
        const double albedo = textures[mat].sample(uv.x(), uv.y(), footprint, options_.trilinear);
        intensity = albedo * (light.ambient + light.diffuse * std::max(0.0, n.dot(light.sun_direction)));
        color = materials[mat].color;
        if (depth) depth[u] = static_cast<float>(t_hit);
      } else {
        const double elevation = std::clamp(d.z() / d.norm(), 0.0, 1.0);
        intensity = light.sky * (0.92 + 0.08 * elevation);
        color = Vector3d(0.8, 0.9, 1.0);
        if (depth) depth[u] = std::numeric_limits<float>::infinity();
      }
      const double value = intensity * options_.gain * 255.0;
      double noise = 0.0;
      if (options_.noise_sigma > 0.0)
        noise = options_.noise_sigma *
                gaussian(options_.noise_seed, static_cast<uint32_t>(cam), static_cast<uint32_t>(row * W + u));
      gray[u] = quantise(value + noise);
      if (rgb) {
        // OpenCV BGR order.
        rgb[3 * u + 0] = quantise(value * color.z() + noise);
        rgb[3 * u + 1] = quantise(value * color.y() + noise);
        rgb[3 * u + 2] = quantise(value * color.x() + noise);
      }
    }
  };

  int threads = options_.threads > 0 ? options_.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, 64);
  std::atomic<int> next_row{0};
  const int cams = options_.render_right ? 2 : 1;
  const auto worker = [&]() {
    std::vector<RTCRayHit> rays(static_cast<size_t>(W));
    std::vector<SurfaceHit> hits(static_cast<size_t>(W));
    std::vector<const Primitive*> hit_prims(static_cast<size_t>(W));
    std::vector<int> hit_index(static_cast<size_t>(W));
    std::vector<double> limit(static_cast<size_t>(W));
    for (;;) {
      const int start = next_row.fetch_add(4);
      if (start >= H) break;
      for (int row = start; row < std::min(H, start + 4); ++row)
        for (int cam = 0; cam < cams; ++cam) shade_row(row, cam, rays, hits, hit_prims, hit_index, limit);
    }
  };
  if (threads == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  }
  return frame;
}

}  // namespace kestrel::sim
