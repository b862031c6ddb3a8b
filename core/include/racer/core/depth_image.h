#pragma once
// The one non-owning depth-image view every stage takes: z-depth in metres (not ray length),
// row-major, 0 = no return, with its capture time. Owners (the renderer's image, a decoded
// dataset frame) hand out views.

#include <cstddef>

namespace racer::core {

struct DepthImageView {
  int width = 0;
  int height = 0;
  const float* depth = nullptr;  ///< width * height values, row-major (index v * width + u)
  double t = 0.0;                ///< s, capture time on the source's clock

  float at(int u, int v) const { return depth[static_cast<std::size_t>(v) * width + u]; }
};

}  // namespace racer::core
