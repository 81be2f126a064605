// Randomised scenes for training and accuracy datasets (sf-synth-export --randomize): varied
// arm shapes and sizes, sleeve and tissue textures and colours, lighting, exposure, noise,
// camera poses (always looking at the arm) and occluding instruments.
#pragma once

#include <cstdint>

#include "synth/scene.h"

namespace sf::synth {

// A random scene derived from `base` (camera calibration, tracking set-up and perturbations
// are kept). Deterministic for a seed; always passes validateScene().
Scene randomScene(uint64_t seed, const Scene &base = Scene());

} // namespace sf::synth
