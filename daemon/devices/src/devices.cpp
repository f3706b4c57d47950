#include "handeye/devices/devices.h"

namespace handeye::devices {

const char* to_string(State state) {
  switch (state) {
    case State::disconnected:
      return "disconnected";
    case State::connecting:
      return "connecting";
    case State::ready:
      return "ready";
    case State::busy:
      return "busy";
    case State::fault:
      return "fault";
  }
  return "unknown";
}

nlohmann::json to_json(const Status& status) {
  nlohmann::json j = {{"state", to_string(status.state)}};
  if (!status.reason.empty()) j["reason"] = status.reason;
  return j;
}

nlohmann::json to_json(const abb::FlangePose& pose) {
  return {{"position_mm", pose.position_mm}, {"quaternion", pose.quaternion}};
}

}  // namespace handeye::devices
