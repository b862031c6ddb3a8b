#include "racer/apps/plot.h"

#include <opencv2/imgproc.hpp>
#include <vector>

namespace racer::apps {

void drawGateTopView(cv::Mat* image, const core::Gate& gate, const TopViewPixel& px) {
  constexpr int kPathSamples = 200;      // centre path over kPathSamples * kPathStep s
  constexpr double kPathStep = 0.05;     // s
  constexpr double kNormalLength = 1.2;  // m, arrow along the normal
  constexpr double kLabelOffset = 1.5;   // m, id beside the bar
  const Eigen::Vector3d n = gate.normal();
  Eigen::Vector3d h = Eigen::Vector3d::UnitZ().cross(n);  // horizontal, in the gate plane
  h = h.norm() < 1e-9 ? Eigen::Vector3d::UnitY() : h.normalized();
  const double half = gate.extent();
  if (gate.isMoving()) {
    std::vector<cv::Point> path;
    for (int k = 0; k <= kPathSamples; ++k)
      path.push_back(px(gate.motion->position(kPathStep * k)));
    cv::polylines(*image, path, false, cv::Scalar(120, 120, 120), 1, cv::LINE_AA);
  }
  const cv::Scalar black(0, 0, 0);
  cv::line(*image, px(gate.center - half * h), px(gate.center + half * h), black, 3, cv::LINE_AA);
  cv::arrowedLine(*image, px(gate.center), px(gate.center + kNormalLength * n), black, 1,
                  cv::LINE_AA);
  cv::putText(*image, gate.id, px(gate.center + kLabelOffset * h), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              black, 1, cv::LINE_AA);
}

}  // namespace racer::apps
