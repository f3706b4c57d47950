#pragma once
// The control API: every JSON-RPC method of handeyed (docs/json-rpc.md), bound from one table
// (name, how its params are read, its body over the service's core). Parameter checks name the
// field; errors are handeye::Errors that the dispatcher maps by kind (rpc::error_of), a device's
// with the device named; requests that move the robot are logged with the caller's credentials.
// Each handler holds the core for as long as it runs (a weak_ptr in the table, locked per call).
#include "handeye/rpc/dispatch.h"

#include <memory>

namespace handeye {

struct ServiceCore;

void register_control_api(rpc::Dispatcher& dispatcher, const std::shared_ptr<ServiceCore>& core);

}  // namespace handeye
