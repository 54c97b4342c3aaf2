#include "objects/map_association.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <vector>

#include "objects/class_registry.h"

namespace dspslam::objects {
namespace {

using ::testing::ElementsAre;
using ::testing::IsEmpty;

// World frame of the SLAM map: the first camera's, y down, so the ground plane is x–z. Scenes
// are given as (x, z) on the ground, with a height y that must not matter.
geometry::Vec3 Ground(double x, double z, double y = 0.0) { return {x, y, z}; }

MapObjectState Object(std::uint64_t id, const char* cls, geometry::Vec3 p, bool tracked = true) {
  return {id, cls, p, tracked};
}

ObjectCandidate Candidate(const char* cls, geometry::Vec3 p, int points = 200) {
  return {cls, p, points};
}

ClassRegistry Registry(AssociationMode mode, bool second_pass = true) {
  ObjectsOptions o;
  o.association = mode;
  o.second_pass = second_pass;
  return ClassRegistry(o);
}

// candidate → object id.
std::map<int, std::uint64_t> Associated(const AssociationResult& r) {
  std::map<int, std::uint64_t> out;
  for (const auto& a : r.associations) out[a.candidate] = a.object_id;
  return out;
}

TEST(MapAssociation, GroundPlaneDistanceIgnoresHeight) {
  const geometry::Vec3 up(0, -1, 0);
  EXPECT_DOUBLE_EQ(GroundPlaneDistance(Ground(0, 0, 0), Ground(3, 4, -2.5), up), 5.0);
  EXPECT_DOUBLE_EQ(GroundPlaneDistance(Ground(1, 1), Ground(1, 1, 7), geometry::Vec3(0, 3, 0)),
                   0.0);
  EXPECT_THROW(GroundPlaneDistance(Ground(0, 0), Ground(1, 1), geometry::Vec3::Zero()),
               std::invalid_argument);
}

// Fig. "map objects association" (c): a bus whose box centre moved 7 m along its length (only
// its rear was in view this time) next to a car in the neighbouring lane. r_bus = 11.45 m keeps
// the bus; the fixed 5 m radius misses it and would create a duplicate bus. Class consistency
// keeps the car off the bus and the other way round.
TEST(MapAssociation, BusNextToCar) {
  const std::vector<MapObjectState> map = {Object(1, "bus", Ground(0, 20)),
                                           Object(2, "car", Ground(3.5, 20))};
  const std::vector<ObjectCandidate> cands = {Candidate("bus", Ground(0, 27)),
                                              Candidate("car", Ground(3.6, 20.4))};
  const AssociationResult r = AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius));
  EXPECT_EQ(Associated(r), (std::map<int, std::uint64_t>{{0, 1}, {1, 2}}));
  EXPECT_THAT(r.new_objects, IsEmpty());

  const AssociationResult f = AssociateWithMap(map, cands, Registry(AssociationMode::kFixedRadius));
  EXPECT_EQ(Associated(f), (std::map<int, std::uint64_t>{{1, 2}}));
  EXPECT_THAT(f.new_objects, ElementsAre(0));  // missed: a second bus
}

// Fig. (d): two pedestrians 1 m apart. The one in the map is hidden this keyframe and only its
// neighbour is detected; 1 m > r_ped = 0.77 m, so r_c makes the neighbour a new object while
// the fixed 5 m radius hands it to the hidden one (a false association).
TEST(MapAssociation, TwoPedestriansOneMetreApart) {
  const std::vector<MapObjectState> map = {Object(7, "pedestrian", Ground(2, 10))};
  const std::vector<ObjectCandidate> neighbour_only = {Candidate("pedestrian", Ground(3, 10))};
  const AssociationResult r =
      AssociateWithMap(map, neighbour_only, Registry(AssociationMode::kClassRadius));
  EXPECT_THAT(r.associations, IsEmpty());
  EXPECT_THAT(r.new_objects, ElementsAre(0));
  const AssociationResult f =
      AssociateWithMap(map, neighbour_only, Registry(AssociationMode::kFixedRadius));
  EXPECT_EQ(Associated(f), (std::map<int, std::uint64_t>{{0, 7}}));  // wrong

  // Both seen (the first moved 0.2 m): each its own, in both modes.
  const std::vector<ObjectCandidate> both = {Candidate("pedestrian", Ground(3, 10.1)),
                                             Candidate("pedestrian", Ground(2.2, 10))};
  for (auto mode : {AssociationMode::kClassRadius, AssociationMode::kFixedRadius}) {
    const AssociationResult b = AssociateWithMap(map, both, Registry(mode));
    EXPECT_EQ(Associated(b), (std::map<int, std::uint64_t>{{1, 7}}));
    EXPECT_THAT(b.new_objects, ElementsAre(0));
  }
}

// An object seen again after a tracking loss: it is not among the tracked objects, and the
// relocalised pose has drifted. The second, global pass finds it (2.9 m < r_car); without that
// pass a duplicate car is created.
TEST(MapAssociation, CarReSeenAfterDrift) {
  const std::vector<MapObjectState> map = {Object(3, "car", Ground(10, 0), /*tracked=*/false),
                                           Object(4, "car", Ground(-20, 5))};
  const std::vector<ObjectCandidate> cands = {Candidate("car", Ground(12.5, 1.5))};
  const AssociationResult r = AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius));
  ASSERT_EQ(r.associations.size(), 1u);
  EXPECT_EQ(r.associations[0].object_id, 3u);
  EXPECT_EQ(r.associations[0].pass, 2);
  EXPECT_NEAR(r.associations[0].distance, std::hypot(2.5, 1.5), 1e-12);
  EXPECT_THAT(r.new_objects, IsEmpty());

  const AssociationResult no_second =
      AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius, false));
  EXPECT_THAT(no_second.associations, IsEmpty());
  EXPECT_THAT(no_second.new_objects, ElementsAre(0));
}

// Re-seen after a loop: a bus 8 m off (r_bus finds it, 5 m does not) and, near a lost
// motorcycle, a different motorcycle 3 m away (5 m takes it for the lost one, r_moto = 2.2 m
// does not).
TEST(MapAssociation, SecondPassRadiiPerClass) {
  const std::vector<MapObjectState> map = {Object(1, "bus", Ground(0, 50), false),
                                           Object(2, "motorcycle", Ground(10, 50), false)};
  const std::vector<ObjectCandidate> cands = {Candidate("bus", Ground(0, 58)),
                                              Candidate("motorcycle", Ground(13, 50))};
  const AssociationResult r = AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius));
  EXPECT_EQ(Associated(r), (std::map<int, std::uint64_t>{{0, 1}}));
  EXPECT_THAT(r.new_objects, ElementsAre(1));
  const AssociationResult f = AssociateWithMap(map, cands, Registry(AssociationMode::kFixedRadius));
  EXPECT_EQ(Associated(f), (std::map<int, std::uint64_t>{{1, 2}}));
  EXPECT_THAT(f.new_objects, ElementsAre(0));
}

// An object whose box still holds LiDAR points is in place, and the front end narrows its gate
// to its class's footprint in its own frame (±l_c/2 along, ±w_c/2 across). Motorcycles parked
// side by side 0.97 m apart: with the round r_moto = 2.2 m the parked one whose own detection
// was missed takes its neighbour's box; the footprint gate (±0.37 m across) does not, yet takes
// a box centre that slid 0.9 m along the length.
TEST(MapAssociation, FootprintGateOfAnObjectInPlace) {
  // Heading along the world's z (forward), object y left = world −x, z up = world −y.
  geometry::Mat3 R_world_obj;
  R_world_obj << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  MapObjectState parked = Object(5, "motorcycle", Ground(0, 10));
  const ClassRegistry registry = Registry(AssociationMode::kClassRadius);
  const std::vector<ObjectCandidate> neighbour = {Candidate("motorcycle", Ground(0.97, 10))};
  EXPECT_EQ(Associated(AssociateWithMap({parked}, neighbour, registry)),
            (std::map<int, std::uint64_t>{{0, 5}}));  // round radius: wrong

  const ClassOptions& c = registry.Get("motorcycle");
  parked.gate_half_extents = geometry::Vec2(0.5 * c.length_m, 0.5 * c.width_m);
  parked.R_world_obj = R_world_obj;
  const AssociationResult gated = AssociateWithMap({parked}, neighbour, registry);
  EXPECT_THAT(gated.associations, IsEmpty());
  EXPECT_THAT(gated.new_objects, ElementsAre(0));
  const std::vector<ObjectCandidate> slid = {Candidate("motorcycle", Ground(0.1, 10.9))};
  EXPECT_EQ(Associated(AssociateWithMap({parked}, slid, registry)),
            (std::map<int, std::uint64_t>{{0, 5}}));
}

TEST(MapAssociation, FirstPassTakesTheNearestSameClassCandidate) {
  const std::vector<MapObjectState> map = {Object(1, "car", Ground(0, 10)),
                                           Object(2, "car", Ground(6, 10))};
  const std::vector<ObjectCandidate> cands = {
      Candidate("car", Ground(5.5, 10)),         // object 2's
      Candidate("car", Ground(0.5, 10)),         // object 1's
      Candidate("motorcycle", Ground(0.1, 10)),  // nearest to object 1, but another class
  };
  const AssociationResult r = AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius));
  EXPECT_EQ(Associated(r), (std::map<int, std::uint64_t>{{0, 2}, {1, 1}}));
  for (const auto& a : r.associations) EXPECT_EQ(a.pass, 1);
  EXPECT_THAT(r.new_objects, ElementsAre(2));
}

TEST(MapAssociation, SecondPassIsClosestFirstNotMapOrder) {
  // Two lost cars; one candidate between them, nearer to the second object in map order.
  const std::vector<MapObjectState> map = {Object(1, "car", Ground(0, 0), false),
                                           Object(2, "car", Ground(4, 0), false)};
  const std::vector<ObjectCandidate> cands = {Candidate("car", Ground(3, 0))};
  const AssociationResult r = AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius));
  EXPECT_EQ(Associated(r), (std::map<int, std::uint64_t>{{0, 2}}));
}

TEST(MapAssociation, PointCountsGateAssociationAndCreation) {
  // REFERENCE §5: ≥ 25 points to associate, ≥ 50 to create.
  const std::vector<MapObjectState> map = {Object(1, "car", Ground(0, 10))};
  const std::vector<ObjectCandidate> cands = {
      Candidate("car", Ground(0.3, 10), 30),    // associates
      Candidate("car", Ground(20, 10), 30),     // would be new, too few points to create
      Candidate("car", Ground(40, 10), 50),     // new
      Candidate("car", Ground(0.1, 10), 24),    // nearest, but too few to associate
      Candidate("truck", Ground(60, 10), 500),  // no such class
  };
  const AssociationResult r = AssociateWithMap(map, cands, Registry(AssociationMode::kClassRadius));
  EXPECT_EQ(Associated(r), (std::map<int, std::uint64_t>{{0, 1}}));
  EXPECT_THAT(r.new_objects, ElementsAre(2));
  EXPECT_THAT(r.dropped, ElementsAre(1, 3, 4));
}

TEST(MapAssociation, EmptyInputs) {
  const ClassRegistry registry = Registry(AssociationMode::kClassRadius);
  const AssociationResult none = AssociateWithMap({}, {}, registry);
  EXPECT_THAT(none.associations, IsEmpty());
  EXPECT_THAT(none.new_objects, IsEmpty());
  const AssociationResult fresh = AssociateWithMap(
      {}, {Candidate("bus", Ground(0, 0)), Candidate("car", Ground(1, 1))}, registry);
  EXPECT_THAT(fresh.new_objects, ElementsAre(0, 1));
}

}  // namespace
}  // namespace dspslam::objects
