#pragma once
// Shared drawing for the top-view PNGs of `racer simulate` and `racer replay`.

#include <Eigen/Core>
#include <functional>
#include <opencv2/core.hpp>

#include "racer/core/track.h"

namespace racer::apps {

/// Maps a world point to its pixel in a top view.
using TopViewPixel = std::function<cv::Point(const Eigen::Vector3d& p_world)>;

/// A gate seen from above: a bar across its opening, an arrow along its normal (the flying
/// direction) and its id; for a moving gate also the path of its centre over 10 s, in grey.
void drawGateTopView(cv::Mat* image, const core::Gate& gate, const TopViewPixel& px);

}  // namespace racer::apps
