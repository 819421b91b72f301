// Synthetic worlds: static analytic obstacles, a ground plane, walking people, procedural
// materials, plus the suggested start/goal/trajectory of a scene. Loaded from
// config/worlds/*.yaml (schema in docs/sim.md) and validated with kestrel::Parameters, so
// unknown keys, wrong types and NaN give "file:line: key: message" InputErrors.
//
// Frame `map`: x forward at start, y left, z up (REP-103/105), metres; time t in seconds.
// Ground-truth queries (occupied, signed_distance, distance_to_nearest_surface, raycast)
// are exact for the primitives and include the people at time t and the ground plane.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "kestrel/stereo_sim/primitives.h"
#include "kestrel/stereo_sim/texture.h"
#include "kestrel/stereo_sim/trajectory.h"

namespace kestrel::sim {

/// An object of the YAML file (a box, a tree, the iron structure, ...) expanded into
/// primitives; `first_primitive`..+`primitive_count` index World::static_primitives().
struct WorldObject {
  std::string name;
  std::string type;  ///< box | wall | building | tree | pole | cylinder | sphere | ellipsoid |
                     ///< iron_structure | light_stand
  int first_primitive = 0;
  int primitive_count = 0;
};

/// A person walking a closed waypoint loop at constant speed (upright capsule).
struct Person {
  std::string name;
  std::vector<Eigen::Vector2d> waypoints;  ///< map x, y (m); the loop closes back to the first
  double speed = 1.4;                      ///< m/s
  double height = 1.8;                     ///< m
  double radius = 0.25;                    ///< m
  double phase_m = 0.0;                    ///< distance along the loop already walked at t = 0
  double start_time = 0.0;                 ///< s; stands at the phase point before this time
  int material = 0;
  /// Foot position (z = ground height) at time t.
  Eigen::Vector2d position(double t) const;
  double loop_length() const;
};

struct Lighting {
  Eigen::Vector3d sun_direction{0.4, 0.3, 0.866};  ///< unit vector towards the sun, map frame
  double ambient = 0.45;
  double diffuse = 0.6;
  double sky = 0.85;  ///< sky reflectance-equivalent brightness [0, 1]
};

class World {
 public:
  World() = default;
  /// Loads and validates a world file. Throws kestrel::InputError.
  static World load(const std::string& path);
  static World parse(const std::string& yaml_text, const std::string& source);

  const std::string& name() const { return name_; }
  const std::string& description() const { return description_; }
  const std::vector<Material>& materials() const { return materials_; }
  const std::vector<Texture>& textures() const { return textures_; }
  const std::vector<WorldObject>& objects() const { return objects_; }
  const std::vector<Primitive>& static_primitives() const { return primitives_; }
  const std::vector<Person>& people() const { return people_; }
  double ground_height() const { return ground_height_; }
  int ground_material() const { return ground_material_; }
  const Lighting& lighting() const { return lighting_; }

  /// People at time t as capsule primitives (object index = -1 - person index).
  std::vector<Primitive> dynamic_primitives(double t) const;
  /// Static + dynamic primitives at time t (not the ground plane).
  std::vector<Primitive> primitives_at(double t) const;

  /// True when p lies inside any obstacle at time t or below the ground plane.
  bool occupied(const Eigen::Vector3d& p_map, double t = 0.0) const;
  /// Signed distance of the union (ground included): exact outside, < 0 inside
  /// (inside, its magnitude is a lower bound of the penetration depth).
  double signed_distance(const Eigen::Vector3d& p_map, double t = 0.0) const;
  /// Exact unsigned distance (m) to the nearest surface of any primitive or the ground.
  double distance_to_nearest_surface(const Eigen::Vector3d& p_map, double t = 0.0) const;
  /// Exact, brute-force ray cast in double precision: smallest t_ray in (t_min, t_max)
  /// of origin + t_ray * dir hitting a primitive or the ground. Empty = no hit.
  std::optional<double> raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t = 0.0,
                                double t_min = 1e-9, double t_max = 1e30) const;

  /// Bounds of everything in the world (static obstacles, the areas people walk, the
  /// start/goal/trajectory) from the ground height up; `bounds_override` from the YAML
  /// replaces it when given.
  Eigen::AlignedBox3d bounds() const { return bounds_; }

  Eigen::Vector3d start() const { return start_; }
  Eigen::Vector3d goal() const { return goal_; }
  double start_yaw() const { return start_yaw_; }
  const TrajectorySpec& trajectory() const { return trajectory_; }
  uint32_t seed() const { return seed_; }

  /// Adds content programmatically (tests, generated worlds). Call finalize() after.
  int add_material(const Material& material);
  int add_primitive(Primitive primitive, const std::string& object_name, const std::string& type);
  void add_person(const Person& person);
  void set_ground(double height, int material);
  void set_lighting(const Lighting& lighting) { lighting_ = lighting; }
  /// Builds textures and bounds.
  void finalize();

 private:
  std::string name_ = "world";
  std::string description_;
  std::vector<Material> materials_;
  std::vector<Texture> textures_;
  std::vector<WorldObject> objects_;
  std::vector<Primitive> primitives_;
  std::vector<Person> people_;
  double ground_height_ = 0.0;
  int ground_material_ = -1;  ///< -1 = no ground plane
  Lighting lighting_;
  Eigen::AlignedBox3d bounds_;
  std::optional<Eigen::AlignedBox3d> bounds_override_;
  Eigen::Vector3d start_{0, 0, 1};
  Eigen::Vector3d goal_{10, 0, 1};
  double start_yaw_ = 0.0;
  TrajectorySpec trajectory_;
  uint32_t seed_ = 1;
  friend class WorldLoader;
};

/// Reads a trajectory YAML file (the keys of a world's `trajectory:` block at top level:
/// waypoints, speed, yaw, pitch_deg, loop). Throws InputError with file:line.
TrajectorySpec load_trajectory_file(const std::string& path);

/// Directory of the shipped worlds: $KESTREL_WORLDS_DIR, else ./config/worlds, else the
/// source tree this library was built from.
std::string worlds_directory();
/// `name_or_path` is a YAML path or the name of a shipped world ("experiment1").
std::string resolve_world_path(const std::string& name_or_path);
/// Names of the shipped worlds, sorted.
std::vector<std::string> shipped_worlds();

}  // namespace kestrel::sim
