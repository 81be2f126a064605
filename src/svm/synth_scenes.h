// Varied scenes of the project's synthetic renderer (src/synth/) for training and benchmarking
// svmdetect, returned in the same container as the tube test scenes (image, exact mask,
// backbone, camera). Built only when src/synth/ is present (SF_HAVE_SYNTH).
#pragma once

#include <cstdint>

#include "svm/tube_scene.h"

namespace sf {

enum class SynthVariation {
  kTraining, // the ranges the default model is trained on
  kHeldOut,  // other sleeve colour, tissue colour and light than any training scene
};

// Renders one frame of a randomised scene: camera pose, arm shape (scene time), sleeve and
// tissue colours, vessel density, wetness, light and an occluding instrument in some scenes,
// all drawn from @seed. Deterministic.
TubeScene renderSynthScene(uint64_t seed, int width, int height, SynthVariation variation);

} // namespace sf
