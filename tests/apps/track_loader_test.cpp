#include <gtest/gtest.h>

#include "racer/apps/command.h"
#include "racer/io/loaders.h"
#include "racer/io/yaml_field.h"

namespace racer::io {
namespace {

constexpr const char* kTrack = R"(name: t
start: {position: [0, 0, 1]}
gates:
  - {id: A, shape: ring, radius: 1.0, center: [5, 0, 2],
     motion_bound: {max_speed: 2.0, max_excursion: 1.5}}
  - {id: B, shape: ring, radius: 1.0, center: [10, 0, 2]}
sequence: [A, B]
obstacles:
  - {id: O, shape: ellipsoid, center: [7, 1, 2], semi_axes: [0.4, 0.4, 0.8],
     motion_bound: {max_speed: 1.5, max_excursion: 3.0}}
)";

TEST(TrackLoader, PublishedMotionBoundsMakeAStaticMotionMoving) {
  const core::Track track = parseTrack(YamlField::loadText(kTrack, "t.yaml"));
  ASSERT_TRUE(track.gates[0].motion_bound.has_value());
  EXPECT_EQ(track.gates[0].motion_bound->max_speed, 2.0);
  EXPECT_EQ(track.gates[0].motion_bound->max_excursion, 1.5);
  EXPECT_TRUE(track.gates[0].isMoving());
  EXPECT_FALSE(track.gates[1].motion_bound.has_value());
  EXPECT_FALSE(track.gates[1].isMoving());
  ASSERT_TRUE(track.obstacles[0].motion_bound.has_value());
  EXPECT_EQ(track.obstacles[0].motion_bound->max_excursion, 3.0);
}

TEST(TrackLoader, NegativeMotionBoundNamesTheField) {
  std::string text = kTrack;
  text.replace(text.find("max_speed: 2.0"), 14, "max_speed: -1");
  try {
    parseTrack(YamlField::loadText(text, "t.yaml"));
    FAIL() << "accepted a negative bound";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("gates[0].motion_bound.max_speed"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace racer::io
