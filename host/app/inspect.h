// crowdskin inspect: what a glTF model holds, as the loader reads it.
#pragma once

#include "asset/character.h"

#include <string>

namespace cs::app {

// The model's parts, joints, clips, scale (anim::rig_scale) and the loader's warnings, as text or
// JSON ("schema_version", "model", counts, "parts", "clips", "scale", "warnings").
std::string inspect_text(const std::string& model, const asset::Character& c);
std::string inspect_json(const std::string& model, const asset::Character& c);

}  // namespace cs::app
