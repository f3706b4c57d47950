#pragma once
// The control API: every JSON-RPC method of handeyed (docs/json-rpc.md) as a handler over the
// service's core. Parameter checks name the field, device errors become the server's own codes
// by their kind, and requests that move the robot are logged with the caller's credentials.
// Each handler holds the core for as long as it runs (a weak_ptr in the table, locked per call).
#include "handeye/rpc/dispatch.h"

#include <memory>

namespace handeye {

struct ServiceCore;

void register_control_api(rpc::Dispatcher& dispatcher, const std::shared_ptr<ServiceCore>& core);

}  // namespace handeye
