#include "guidance/pair_selection.h"

#include "guidance/object_frame.h"

#include <algorithm>

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

std::vector<image_id_t> Partners(const std::vector<std::pair<image_id_t, image_id_t>>& pairs, image_id_t id) {
  std::vector<image_id_t> partners;
  for (const auto& [a, b] : pairs) {
    EXPECT_EQ(a, id);
    partners.push_back(b);
  }
  std::sort(partners.begin(), partners.end());
  return partners;
}

TEST(PairSelectionTest, WindowPlusPreviousShots) {
  // Shots every 30° around (ids 1-12), then a new shot expected at 95°.
  std::vector<ShotAzimuth> earlier;
  for (int i = 0; i < 12; ++i) earlier.push_back({static_cast<image_id_t>(i + 1), WrapDegrees(30.0 * i), 20.0, true});
  const ShotAzimuth shot{13, 95.0, 20.0, true};
  // Within 45°: 60° (id 3), 90° (id 4), 120° (id 5); previous two: ids 11, 12.
  EXPECT_EQ(Partners(SelectPairs(earlier, shot, PairSelectionOptions()), 13),
            (std::vector<image_id_t>{3, 4, 5, 11, 12}));
  PairSelectionOptions no_previous;
  no_previous.previous_shots = 0;
  EXPECT_EQ(Partners(SelectPairs(earlier, shot, no_previous), 13), (std::vector<image_id_t>{3, 4, 5}));
  // The window edge is inclusive and wraps around +-180°.
  const ShotAzimuth back{13, -165.0, 20.0, true};
  EXPECT_EQ(Partners(SelectPairs(earlier, back, no_previous), 13), (std::vector<image_id_t>{6, 7, 8, 9}));
}

TEST(PairSelectionTest, UnknownAndPolarShotsMatchEverything) {
  std::vector<ShotAzimuth> earlier = {{1, 0.0, 20.0, true}, {2, 90.0, 20.0, true}, {3, 180.0, 80.0, true},
                                      {4, -90.0, 20.0, false}};
  PairSelectionOptions options;
  options.previous_shots = 0;
  // The 80° shot sees the object from above and matches at any azimuth; id 4 has no azimuth yet.
  EXPECT_EQ(Partners(SelectPairs(earlier, {5, 10.0, 20.0, true}, options), 5), (std::vector<image_id_t>{1, 3, 4}));
  EXPECT_EQ(Partners(SelectPairs(earlier, {5, 0.0, 0.0, false}, options), 5), (std::vector<image_id_t>{1, 2, 3, 4}));
  EXPECT_EQ(Partners(SelectPairs(earlier, {5, 0.0, 85.0, true}, options), 5), (std::vector<image_id_t>{1, 2, 3, 4}));
  options.max_azimuth_difference_deg = 0.0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
