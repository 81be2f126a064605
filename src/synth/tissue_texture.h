// Procedural textures of the synthetic scene: the tissue wall (red/pink with mottling,
// vessels and wet patches) and the arm's braided sleeve. Deterministic for a seed.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "synth/scene.h"

namespace sf::synth {

// Square texture, texels packed as B, G, R, gloss (gloss scales the specular lobe).
struct TissueTexture {
  int size = 0;
  std::vector<uint32_t> texels;
};

TissueTexture makeTissueTexture(const TissueSpec &spec, uint64_t seed);

// One period of the braid pattern: CV_32F gains (~1), rows = along the arm, cols = around.
cv::Mat1f makeBraidTexture(const ArmSpec &spec, uint64_t seed, int size = 64);

} // namespace sf::synth
