#include "kestrel/stereo_sim/world.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/common/parameters.h"

namespace kestrel::sim {

namespace fs = std::filesystem;
using Eigen::Vector2d;
using Eigen::Vector3d;

// ---------------------------------------------------------------------------------------------
// People

double Person::loop_length() const {
  double len = 0.0;
  for (size_t i = 0; i < waypoints.size(); ++i) len += (waypoints[(i + 1) % waypoints.size()] - waypoints[i]).norm();
  return len;
}

Vector2d Person::position(double t) const {
  const double total = loop_length();
  if (waypoints.size() < 2 || total <= 0.0) return waypoints.empty() ? Vector2d::Zero() : waypoints.front();
  double s = std::fmod(phase_m + speed * std::max(0.0, t - start_time), total);
  if (s < 0) s += total;
  for (size_t i = 0; i < waypoints.size(); ++i) {
    const Vector2d& a = waypoints[i];
    const Vector2d& b = waypoints[(i + 1) % waypoints.size()];
    const double len = (b - a).norm();
    if (s <= len || i + 1 == waypoints.size()) return len > 0 ? Vector2d(a + (b - a) * (std::min(s, len) / len)) : a;
    s -= len;
  }
  return waypoints.front();
}

// ---------------------------------------------------------------------------------------------
// World content and queries

int World::add_material(const Material& material) {
  for (size_t i = 0; i < materials_.size(); ++i)
    if (materials_[i].name == material.name) {
      materials_[i] = material;
      return static_cast<int>(i);
    }
  materials_.push_back(material);
  return static_cast<int>(materials_.size()) - 1;
}

int World::add_primitive(Primitive primitive, const std::string& object_name, const std::string& type) {
  if (objects_.empty() || objects_.back().name != object_name) {
    WorldObject obj;
    obj.name = object_name;
    obj.type = type;
    obj.first_primitive = static_cast<int>(primitives_.size());
    objects_.push_back(obj);
  }
  primitive.object = static_cast<int>(objects_.size()) - 1;
  primitive.texture_seed = hash_combine(seed_, static_cast<uint32_t>(primitives_.size()));
  primitives_.push_back(primitive);
  objects_.back().primitive_count++;
  return static_cast<int>(primitives_.size()) - 1;
}

void World::add_person(const Person& person) { people_.push_back(person); }

void World::set_ground(double height, int material) {
  ground_height_ = height;
  ground_material_ = material;
}

void World::finalize() {
  // Only materials something uses get a generated tile (generation dominates load time).
  std::vector<char> used(materials_.size(), 0);
  for (const Primitive& p : primitives_) used.at(p.material) = 1;
  for (const Person& person : people_) used.at(person.material) = 1;
  if (ground_material_ >= 0) used.at(ground_material_) = 1;
  textures_.clear();
  textures_.reserve(materials_.size());
  for (size_t i = 0; i < materials_.size(); ++i) {
    Material m = materials_[i];
    if (!used[i]) m.pattern = TexturePattern::kUniform;
    textures_.emplace_back(m);
  }
  Eigen::AlignedBox3d box;
  for (const Primitive& p : primitives_) box.extend(sim::bounds(p));
  for (const Person& person : people_)
    for (const Vector2d& w : person.waypoints) {
      box.extend(Vector3d(w.x() - person.radius, w.y() - person.radius, ground_height_));
      box.extend(Vector3d(w.x() + person.radius, w.y() + person.radius, ground_height_ + person.height));
    }
  box.extend(start_);
  box.extend(goal_);
  for (const Vector3d& w : trajectory_.waypoints) box.extend(w);
  if (ground_material_ >= 0 && !box.isEmpty()) box.min().z() = std::min(box.min().z(), ground_height_);
  bounds_ = bounds_override_ ? *bounds_override_ : box;
}

std::vector<Primitive> World::dynamic_primitives(double t) const {
  std::vector<Primitive> out;
  out.reserve(people_.size());
  for (size_t i = 0; i < people_.size(); ++i) {
    const Person& person = people_[i];
    Primitive p;
    p.type = PrimitiveType::kCapsule;
    const Vector2d xy = person.position(t);
    p.T_map_local = Eigen::Isometry3d::Identity();
    p.T_map_local.translation() = Vector3d(xy.x(), xy.y(), ground_height_);
    p.size = Vector3d(person.radius, person.radius, person.height);
    p.material = person.material;
    p.object = -1 - static_cast<int>(i);
    p.texture_seed = hash_combine(seed_ + 7777, static_cast<uint32_t>(i));
    out.push_back(p);
  }
  return out;
}

std::vector<Primitive> World::primitives_at(double t) const {
  std::vector<Primitive> all = primitives_;
  const std::vector<Primitive> dyn = dynamic_primitives(t);
  all.insert(all.end(), dyn.begin(), dyn.end());
  return all;
}

double World::signed_distance(const Vector3d& p, double t) const {
  double d = ground_material_ >= 0 ? p.z() - ground_height_ : std::numeric_limits<double>::infinity();
  for (const Primitive& prim : primitives_at(t)) d = std::min(d, sim::signed_distance(prim, p));
  return d;
}

bool World::occupied(const Vector3d& p, double t) const { return signed_distance(p, t) < 0.0; }

double World::distance_to_nearest_surface(const Vector3d& p, double t) const {
  double d = ground_material_ >= 0 ? std::abs(p.z() - ground_height_) : std::numeric_limits<double>::infinity();
  for (const Primitive& prim : primitives_at(t)) d = std::min(d, std::abs(sim::signed_distance(prim, p)));
  return d;
}

std::optional<double> World::raycast(const Vector3d& o, const Vector3d& d, double t, double t_min,
                                     double t_max) const {
  double best = t_max;
  if (ground_material_ >= 0 && d.z() != 0.0) {
    const double tg = (ground_height_ - o.z()) / d.z();
    if (tg > t_min && tg < best) best = tg;
  }
  SurfaceHit hit;
  for (const Primitive& prim : primitives_at(t))
    if (intersect(prim, o, d, t_min, best, &hit)) best = hit.t;
  if (best < t_max) return best;
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// YAML loading

namespace {

constexpr double kDeg = M_PI / 180.0;

std::vector<Material> builtin_materials() {
  const auto m = [](const char* name, TexturePattern pattern, double albedo, double contrast, double tile,
                    Vector3d color) {
    Material mat;
    mat.name = name;
    mat.pattern = pattern;
    mat.albedo = albedo;
    mat.contrast = contrast;
    mat.tile_m = tile;
    mat.color = color;
    return mat;
  };
  return {
      m("grass", TexturePattern::kNoise, 0.42, 0.75, 6.0, {0.45, 0.75, 0.35}),
      m("asphalt", TexturePattern::kNoise, 0.35, 0.6, 4.0, {0.8, 0.8, 0.85}),
      m("bark", TexturePattern::kBark, 0.45, 0.8, 2.0, {0.7, 0.5, 0.35}),
      m("leaves", TexturePattern::kFoliage, 0.5, 0.9, 3.0, {0.35, 0.7, 0.3}),
      m("bricks", TexturePattern::kBricks, 0.5, 0.7, 4.0, {0.85, 0.5, 0.4}),
      m("concrete", TexturePattern::kNoise, 0.6, 0.55, 3.0, {0.85, 0.85, 0.8}),
      m("metal", TexturePattern::kMetal, 0.55, 0.8, 3.0, {0.6, 0.65, 0.7}),
      m("clothes", TexturePattern::kNoise, 0.45, 0.85, 1.0, {0.3, 0.35, 0.8}),
      m("textureless", TexturePattern::kUniform, 0.7, 0.0, 1.0, {0.9, 0.9, 0.9}),
  };
}

[[noreturn]] void node_fail(const std::string& source, const std::string& field, const YAML::Node& n,
                            const std::string& msg) {
  throw InputError(source, field, msg, n && n.Mark().line >= 0 ? n.Mark().line + 1 : -1);
}

/// A list of numbers of fixed (or one of several) lengths from a raw node.
std::vector<double> numbers(const std::string& source, const std::string& field, const YAML::Node& n,
                            std::initializer_list<size_t> sizes) {
  if (!n.IsSequence()) node_fail(source, field, n, "expected a list of numbers");
  std::vector<double> v;
  for (const auto& item : n) {
    double x = 0;
    try {
      if (!item.IsScalar()) node_fail(source, field, item, "expected a number");
      x = item.as<double>();
    } catch (const YAML::Exception&) {
      node_fail(source, field, item, "expected a number, got '" + item.Scalar() + "'");
    }
    if (!std::isfinite(x)) node_fail(source, field, item, "must be finite");
    v.push_back(x);
  }
  if (std::find(sizes.begin(), sizes.end(), v.size()) == sizes.end()) {
    std::string want;
    for (size_t s : sizes) want += (want.empty() ? "" : " or ") + std::to_string(s);
    node_fail(source, field, n, "expected " + want + " numbers, got " + std::to_string(v.size()));
  }
  return v;
}

/// Parameters has no accessor for lists of lists; reading the key as a string records it
/// as read (so reject_unknown() accepts it) and the raw node is validated by the caller.
void mark_read(const Parameters& p, const std::string& key) {
  try {
    (void)p.get_string(key, "");
  } catch (const InputError&) {
  }
}

Vector3d vec3(const Parameters& p, const std::string& key) {
  const auto v = p.get_doubles(key, {}, 3);
  return Vector3d(v[0], v[1], v[2]);
}

}  // namespace

class WorldLoader {
 public:
  WorldLoader(World* world, std::string source) : w_(*world), source_(std::move(source)) {}

  void load(const YAML::Node& root) {
    if (!root.IsMap()) node_fail(source_, "<root>", root, "a world file must be a YAML map");
    const Parameters top(root, source_);
    static const std::set<std::string> list_keys{"objects", "people"};
    w_.name_ = top.get_string("name", fs::path(source_).stem().string());
    w_.description_ = top.get_string("description", "");
    w_.seed_ = static_cast<uint32_t>(top.get_int("seed", 1, 0, 0xffffffffL));
    for (const Material& m : builtin_materials()) {
      Material seeded = m;
      seeded.seed = hash_combine(w_.seed_, static_cast<uint32_t>(std::hash<std::string>{}(m.name) & 0xffffffffU));
      w_.add_material(seeded);
    }
    load_materials(top.child("materials"));
    {
      const Parameters g = top.child("ground");
      const bool enabled = g.get_bool("enabled", true);
      const double h = g.get_double("height", 0.0, -1000.0, 1000.0);
      const int mat = material(g, "material", "grass");
      w_.set_ground(h, enabled ? mat : -1);
      g.reject_unknown();
    }
    {
      const Parameters l = top.child("lighting");
      Lighting light;
      const Vector3d sun = l.has("sun_direction") ? vec3(l, "sun_direction") : light.sun_direction;
      if (sun.norm() < 1e-9) l.fail("sun_direction", "must be a non-zero vector");
      light.sun_direction = sun.normalized();
      light.ambient = l.get_double("ambient", light.ambient, 0.0, 2.0);
      light.diffuse = l.get_double("diffuse", light.diffuse, 0.0, 2.0);
      light.sky = l.get_double("sky", light.sky, 0.0, 1.0);
      l.reject_unknown();
      w_.lighting_ = light;
    }
    if (top.has("bounds")) {
      const Parameters b = top.child("bounds");
      const Vector3d lo = vec3(b, "min"), hi = vec3(b, "max");
      if ((hi - lo).minCoeff() <= 0) b.fail("max", "bounds max must exceed min on every axis");
      b.reject_unknown();
      w_.bounds_override_ = Eigen::AlignedBox3d(lo, hi);
    }
    if (top.has("start")) w_.start_ = vec3(top, "start");
    if (top.has("goal")) w_.goal_ = vec3(top, "goal");
    w_.start_yaw_ = top.get_double("start_yaw_deg", 0.0, -360.0, 360.0) * kDeg;
    const YAML::Node objects = root["objects"];
    if (objects) {
      if (!objects.IsSequence()) node_fail(source_, "objects", objects, "expected a list of objects");
      for (size_t i = 0; i < objects.size(); ++i) load_object(objects[i], "objects[" + std::to_string(i) + "]");
    }
    const YAML::Node people = root["people"];
    if (people) {
      if (!people.IsSequence()) node_fail(source_, "people", people, "expected a list of people");
      for (size_t i = 0; i < people.size(); ++i) load_person(people[i], "people[" + std::to_string(i) + "]");
    }
    if (top.has("trajectory")) load_trajectory(top.child("trajectory"));
    // Unknown top-level keys (list keys are read through the raw node above).
    for (const auto& kv : root) {
      const std::string key = kv.first.Scalar();
      if (list_keys.count(key)) continue;
      static const std::set<std::string> known{"name", "description", "seed", "materials", "ground", "lighting",
                                               "bounds", "start", "goal", "start_yaw_deg", "trajectory"};
      if (!known.count(key)) node_fail(source_, key, kv.first, "unknown parameter");
    }
    w_.finalize();
  }

 private:
  int material(const Parameters& p, const std::string& key, const std::string& fallback) {
    const std::string name = p.get_string(key, fallback);
    for (size_t i = 0; i < w_.materials_.size(); ++i)
      if (w_.materials_[i].name == name) return static_cast<int>(i);
    p.fail(key, "unknown material '" + name + "'");
  }

  void load_materials(const Parameters& mats) {
    if (!mats.node() || mats.node().IsNull()) return;
    for (const auto& kv : mats.node()) {
      const std::string name = kv.first.Scalar();
      const Parameters p = mats.child(name);
      Material m;
      m.name = name;
      try {
        m.pattern = parse_texture_pattern(p.get_choice("pattern", "noise", texture_pattern_names()));
      } catch (const std::invalid_argument& e) {
        p.fail("pattern", e.what());
      }
      m.albedo = p.get_double("albedo", 0.5, 0.0, 1.0);
      m.contrast = p.get_double("contrast", m.pattern == TexturePattern::kUniform ? 0.0 : 0.6, 0.0, 1.0);
      m.tile_m = p.get_double("tile", 4.0, 0.05, 1000.0);
      if (p.has("color")) {
        m.color = vec3(p, "color");
        if (m.color.minCoeff() < 0 || m.color.maxCoeff() > 1) p.fail("color", "components must be in [0, 1]");
      }
      m.seed = static_cast<uint32_t>(
          p.get_int("seed", hash_combine(w_.seed_, static_cast<uint32_t>(std::hash<std::string>{}(name))), 0,
                    0xffffffffL));
      p.reject_unknown();
      w_.add_material(m);
    }
  }

  /// Object placement: `center: [x,y,z]`, or `position: [x,y]` standing on the ground.
  Vector3d base_point(const Parameters& p, double half_height, bool need_center) {
    if (p.has("center")) return vec3(p, "center");
    if (!p.has("position")) p.fail(need_center ? "center" : "position", "missing");
    const auto v = p.get_doubles("position", {}, 2);
    return Vector3d(v[0], v[1], w_.ground_height_ + half_height);
  }

  double positive(const Parameters& p, const std::string& key, double fallback) {
    return p.get_double(key, fallback, 1e-3, 1e4);
  }

  void add(PrimitiveType type, const Eigen::Isometry3d& T, const Vector3d& size, int mat, const std::string& name,
           const std::string& kind) {
    Primitive prim;
    prim.type = type;
    prim.T_map_local = T;
    prim.size = size;
    prim.material = mat;
    w_.add_primitive(prim, name, kind);
  }

  static Eigen::Isometry3d at(const Vector3d& p, double yaw = 0.0, double pitch = 0.0, double roll = 0.0) {
    return pose_from_xyz_ypr(p, yaw, pitch, roll);
  }

  void load_object(const YAML::Node& node, const std::string& scope) {
    const Parameters p(node, source_, scope);
    if (!node.IsMap()) node_fail(source_, scope, node, "expected a map");
    if (!p.has("type")) p.fail("type", "missing");
    const std::string type = p.get_choice(
        "type", "box",
        {"box", "wall", "building", "tree", "pole", "cylinder", "sphere", "ellipsoid", "iron_structure", "light_stand"});
    const std::string name = p.get_string("name", type + "_" + std::to_string(w_.objects_.size()));
    for (const WorldObject& o : w_.objects_)
      if (o.name == name) p.fail("name", "duplicate object name '" + name + "'");
    const double yaw = p.get_double("yaw_deg", 0.0, -360.0, 360.0) * kDeg;
    const double g = w_.ground_height_;
    if (type == "box" || type == "wall" || type == "building") {
      const Vector3d size = vec3(p, "size");
      if (size.minCoeff() <= 0) p.fail("size", "all extents must be > 0");
      const double pitch = p.get_double("pitch_deg", 0.0, -90.0, 90.0) * kDeg;
      const double roll = p.get_double("roll_deg", 0.0, -90.0, 90.0) * kDeg;
      const Vector3d c = base_point(p, size.z() / 2, true);
      add(PrimitiveType::kBox, at(c, yaw, pitch, roll), size / 2, material(p, "material", "concrete"), name, type);
    } else if (type == "tree") {
      const Vector3d base = base_point(p, 0.0, false);
      const double trunk_r = positive(p, "trunk_radius", 0.2);
      const double trunk_h = positive(p, "trunk_height", 3.0);
      Vector3d radii = Vector3d::Constant(positive(p, "crown_radius", 1.5));
      if (p.has("crown_radii")) radii = vec3(p, "crown_radii");
      if (radii.minCoeff() <= 0) p.fail("crown_radii", "must be > 0");
      const double crown_z = p.get_double("crown_height", trunk_h + 0.6 * radii.z(), 0.0, 1e4);
      const int bark = material(p, "trunk_material", "bark");
      const int leaves = material(p, "crown_material", "leaves");
      add(PrimitiveType::kCylinder, at(base, yaw), Vector3d(trunk_r, trunk_r, trunk_h), bark, name, type);
      add(PrimitiveType::kEllipsoid, at(Vector3d(base.x(), base.y(), base.z() + crown_z), yaw), radii, leaves, name,
          type);
    } else if (type == "pole" || type == "cylinder") {
      const Vector3d base = base_point(p, 0.0, false);
      const double r = positive(p, "radius", type == "pole" ? 0.08 : 0.5);
      const double h = positive(p, "height", type == "pole" ? 3.0 : 2.0);
      add(PrimitiveType::kCylinder, at(base, yaw), Vector3d(r, r, h), material(p, "material", "metal"), name, type);
    } else if (type == "sphere") {
      const double r = positive(p, "radius", 1.0);
      add(PrimitiveType::kEllipsoid, at(base_point(p, r, true)), Vector3d::Constant(r),
          material(p, "material", "concrete"), name, type);
    } else if (type == "ellipsoid") {
      const Vector3d radii = vec3(p, "radii");
      if (radii.minCoeff() <= 0) p.fail("radii", "must be > 0");
      add(PrimitiveType::kEllipsoid, at(base_point(p, radii.z(), true), yaw), radii,
          material(p, "material", "concrete"), name, type);
    } else if (type == "iron_structure") {
      load_iron_structure(p, name, yaw, g);
    } else if (type == "light_stand") {
      const Vector3d base = base_point(p, 0.0, false);
      const double h = positive(p, "height", 3.5);
      const double r = positive(p, "pole_radius", 0.06);
      const std::vector<double> lamp = p.get_doubles("lamp_size", {0.6, 0.4, 0.3}, 3);
      const int mat = material(p, "material", "metal");
      const Eigen::Isometry3d T = at(base, yaw);
      add(PrimitiveType::kBox, T * at(Vector3d(0, 0, 0.03)), Vector3d(0.35, 0.35, 0.03), mat, name, type);
      add(PrimitiveType::kCylinder, T, Vector3d(r, r, h), mat, name, type);
      add(PrimitiveType::kBox, T * at(Vector3d(0, 0, h + lamp[2] / 2)), Vector3d(lamp[0], lamp[1], lamp[2]) / 2,
          material(p, "lamp_material", "concrete"), name, type);
    }
    p.reject_unknown();
  }

  // The thesis' "radar"/iron tank: a rectangular base with wing-like tilted plates on top,
  // arranged as V-shaped pairs along the long axis.
  void load_iron_structure(const Parameters& p, const std::string& name, double yaw, double g) {
    const Vector3d base_size = p.has("base_size") ? vec3(p, "base_size") : Vector3d(4.0, 2.5, 1.6);
    if (base_size.minCoeff() <= 0) p.fail("base_size", "all extents must be > 0");
    const auto v = p.get_doubles("position", {}, 2);
    if (v.empty()) p.fail("position", "missing");
    const int pairs = static_cast<int>(p.get_int("wing_pairs", 2, 1, 20));
    const double wing_w = positive(p, "wing_width", 1.6);
    const double wing_t = positive(p, "wing_thickness", 0.06);
    const double tilt = p.get_double("wing_tilt_deg", 35.0, 0.0, 85.0) * kDeg;
    const double mast_h = p.get_double("mast_height", 0.8, 0.0, 100.0);
    const int mat = material(p, "material", "metal");
    const int wing_mat = material(p, "wing_material", "metal");
    const Eigen::Isometry3d T = at(Vector3d(v[0], v[1], g), yaw);
    add(PrimitiveType::kBox, T * at(Vector3d(0, 0, base_size.z() / 2)), base_size / 2, mat, name, "iron_structure");
    const double top = base_size.z();
    if (mast_h > 0)
      add(PrimitiveType::kCylinder, T * at(Vector3d(0, 0, top)), Vector3d(0.12, 0.12, mast_h), mat, name,
          "iron_structure");
    const double seg = base_size.x() / pairs;
    for (int i = 0; i < pairs; ++i) {
      const double x = -base_size.x() / 2 + (i + 0.5) * seg;
      for (int side : {-1, 1}) {
        const double y = side * (0.5 * wing_w * std::cos(tilt) + 0.1);
        const double z = top + mast_h * 0.5 + 0.5 * wing_w * std::sin(tilt);
        add(PrimitiveType::kBox, T * at(Vector3d(x, y, z), 0.0, 0.0, side * tilt),
            Vector3d(0.45 * seg, wing_w / 2, wing_t / 2), wing_mat, name, "iron_structure");
      }
    }
  }

  std::vector<Vector2d> xy_list(const std::string& field, const YAML::Node& n) {
    if (!n || !n.IsSequence() || n.size() < 2) node_fail(source_, field, n, "expected a list of >= 2 [x, y] points");
    std::vector<Vector2d> out;
    for (size_t i = 0; i < n.size(); ++i) {
      const auto v = numbers(source_, field + "[" + std::to_string(i) + "]", n[i], {2});
      out.emplace_back(v[0], v[1]);
    }
    return out;
  }

  void load_person(const YAML::Node& node, const std::string& scope) {
    if (!node.IsMap()) node_fail(source_, scope, node, "expected a map");
    const Parameters p(node, source_, scope);
    Person person;
    person.name = p.get_string("name", "person_" + std::to_string(w_.people_.size()));
    mark_read(p, "waypoints");  // validated from the raw node below
    person.waypoints = xy_list(scope + ".waypoints", node["waypoints"]);
    for (size_t i = 0; i < person.waypoints.size(); ++i)
      if ((person.waypoints[i] - person.waypoints[(i + 1) % person.waypoints.size()]).norm() < 1e-6)
        p.fail("waypoints", "consecutive waypoints coincide");
    person.speed = p.get_double("speed", 1.4, 0.0, 20.0);
    person.height = p.get_double("height", 1.8, 0.5, 3.0);
    person.radius = p.get_double("radius", 0.25, 0.05, 1.0);
    if (2 * person.radius > person.height) p.fail("radius", "a person must be taller than wide");
    person.phase_m = p.get_double("phase", 0.0, 0.0, 1e6);
    person.start_time = p.get_double("start_time", 0.0, 0.0, 1e6);
    person.material = material(p, "material", "clothes");
    p.reject_unknown();
    w_.add_person(person);
  }

 public:
  TrajectorySpec trajectory_only(const YAML::Node& root) {
    load_trajectory(Parameters(root, source_));
    return w_.trajectory_;
  }

 private:
  void load_trajectory(const Parameters& p) {
    TrajectorySpec spec;
    const YAML::Node wps = p.node()["waypoints"];
    mark_read(p, "waypoints");  // validated from the raw node below
    if (!wps || !wps.IsSequence() || wps.size() < 2) p.fail("waypoints", "expected a list of >= 2 waypoints");
    std::string mode = p.get_choice("yaw", "motion", {"motion", "waypoint"});
    spec.yaw_mode = mode == "motion" ? YawMode::kMotion : YawMode::kWaypoint;
    for (size_t i = 0; i < wps.size(); ++i) {
      const std::string field = "trajectory.waypoints[" + std::to_string(i) + "]";
      const auto v = numbers(source_, field, wps[i], {3, 4});
      if (spec.yaw_mode == YawMode::kWaypoint && v.size() != 4)
        node_fail(source_, field, wps[i], "yaw: waypoint needs [x, y, z, yaw_deg]");
      spec.waypoints.emplace_back(v[0], v[1], v[2]);
      if (v.size() == 4) spec.yaws.push_back(v[3] * kDeg);
      if (i > 0 && (spec.waypoints[i] - spec.waypoints[i - 1]).norm() < 1e-6)
        node_fail(source_, field, wps[i], "coincides with the previous waypoint");
    }
    if (spec.yaw_mode == YawMode::kMotion) spec.yaws.clear();
    spec.speed = p.get_double("speed", 1.0, 1e-3, 100.0);
    spec.pitch = p.get_double("pitch_deg", 0.0, -80.0, 80.0) * kDeg;
    spec.loop = p.get_bool("loop", false);
    p.reject_unknown();
    w_.trajectory_ = spec;
  }

  World& w_;
  std::string source_;
};

namespace {
std::string read_text(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open " + what);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

YAML::Node load_yaml(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source, "", "YAML syntax error: " + e.msg, e.mark.line >= 0 ? e.mark.line + 1 : -1);
  }
}
}  // namespace

World World::parse(const std::string& yaml_text, const std::string& source) {
  const YAML::Node root = load_yaml(yaml_text, source);
  World w;
  WorldLoader(&w, source).load(root);
  return w;
}

TrajectorySpec load_trajectory_file(const std::string& path) {
  const YAML::Node root = load_yaml(read_text(path, "trajectory file"), path);
  if (!root.IsMap()) throw InputError(path, "<root>", "a trajectory file must be a YAML map");
  World scratch;
  return WorldLoader(&scratch, path).trajectory_only(root);
}

World World::load(const std::string& path) { return parse(read_text(path, "world file"), path); }

std::string worlds_directory() {
  if (const char* env = std::getenv("KESTREL_WORLDS_DIR"); env && *env) return env;
  if (fs::is_directory("config/worlds")) return "config/worlds";
  return KESTREL_SIM_WORLDS_DIR;
}

std::string resolve_world_path(const std::string& name_or_path) {
  if (fs::is_regular_file(name_or_path)) return name_or_path;
  const fs::path candidate = fs::path(worlds_directory()) / (name_or_path + ".yaml");
  if (fs::is_regular_file(candidate)) return candidate.string();
  throw InputError(name_or_path, "world", "no such world file or shipped world (looked in " + worlds_directory() + ")");
}

std::vector<std::string> shipped_worlds() {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(worlds_directory(), ec))
    if (entry.path().extension() == ".yaml") names.push_back(entry.path().stem().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace kestrel::sim
