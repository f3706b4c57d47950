#include "handeye/mock/abb_controller.h"

#include "arm_model.h"
#include "handeye/abb/protocol.h"
#include "handeye/common/deadline.h"

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace handeye::mock {
namespace {

namespace asio = boost::asio;
namespace proto = abb::protocol;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

constexpr auto kMergeWindow = std::chrono::milliseconds(20);

}  // namespace

struct MockAbbController::Impl : std::enable_shared_from_this<Impl> {
  Impl(asio::any_io_executor ex, MockAbbOptions opts)
      : executor(ex),
        options(std::move(opts)),
        acceptor(ex),
        move_timer(ex),
        out_signal(ex, Clock::time_point::max()),
        rng(options.seed),
        resting_pose(abb::normalized(options.start_pose)),
        reported(resting_pose) {}

  asio::any_io_executor executor;
  MockAbbOptions options;
  MockAbbFaults faults;
  tcp::acceptor acceptor;
  asio::steady_timer move_timer;
  asio::steady_timer out_signal;  // never expires; cancelled when replies are queued
  std::mt19937 rng;
  bool closed = false;

  // The session (one client at a time, like the module).
  std::shared_ptr<tcp::socket> client;
  std::uint64_t session = 0;  // bumped per session and when one ends
  bool hello_done = false;
  std::optional<abb::FlangePose> staged_target;
  double speed_mm_s = 0.0;
  std::string outgoing;

  // The robot.
  abb::FlangePose resting_pose;  // true pose when not moving
  abb::FlangePose reported;      // what POSE says when not moving
  bool is_moving = false;
  abb::FlangePose move_from, move_to;
  Clock::time_point move_start{};
  Clock::duration move_duration{};
  std::uint64_t move_seq = 0;  // bumped when a move ends, so its coroutine knows it is stale
  int move_request_id = 0;
  bool was_stopped = false;
  std::string why_stopped;
  std::uint64_t stop_count = 0, completed = 0, started = 0, session_count = 0, rejected = 0, request_count = 0;
  double last_speed = 0.0;

  abb::FlangePose true_pose() const {
    if (!is_moving) return resting_pose;
    const double t = move_duration.count() > 0
                         ? std::chrono::duration<double>(Clock::now() - move_start) / move_duration
                         : 1.0;
    return arm::interpolate(move_from, move_to, t);
  }

  abb::RobotPose pose_now() const { return {is_moving ? true_pose() : reported, {0, 0, 0, 0}}; }

  // StopMove + ClearPath: the robot stays where it is now.
  void halt(const std::string& why) {
    if (!is_moving) return;
    resting_pose = true_pose();
    reported = resting_pose;
    is_moving = false;
    ++move_seq;
    was_stopped = true;
    why_stopped = why;
    ++stop_count;
    move_timer.cancel();
  }

  void send(std::uint64_t sess, std::string text) {
    if (sess != session || !client || faults.never_reply) return;
    outgoing += text;
    out_signal.cancel();
  }

  void end_session(std::uint64_t sess, const std::string& why) {
    if (sess != session) return;
    ++session;
    halt("client gone: " + why);
    boost::system::error_code ignored;
    if (client) client->close(ignored);
    client.reset();
    outgoing.clear();
    out_signal.cancel();
  }

  bool reachable(const abb::FlangePose& pose) const {
    if (faults.refuse_unreachable) return false;
    if (options.reachable) return options.reachable(pose);
    return arm::irb120_joints(pose).has_value();
  }

  bool inside_box(const abb::FlangePose& pose) const {
    for (int i = 0; i < 3; ++i)
      if (pose.position_mm[i] < options.limits.workspace.min_mm[i] ||
          pose.position_mm[i] > options.limits.workspace.max_mm[i])
        return false;
    return true;
  }

  static asio::awaitable<void> accept_loop(std::shared_ptr<Impl> self) {
    for (;;) {
      tcp::socket sock(self->executor);
      boost::system::error_code ec;
      co_await self->acceptor.async_accept(sock, asio::redirect_error(asio::use_awaitable, ec));
      if (self->closed) co_return;
      if (ec) continue;
      if (self->client) {
        ++self->rejected;
        sock.close(ec);
        continue;
      }
      auto shared = std::make_shared<tcp::socket>(std::move(sock));
      shared->set_option(tcp::no_delay(true), ec);
      asio::co_spawn(self->executor, serve(self, shared), asio::detached);
    }
  }

  static asio::awaitable<void> serve(std::shared_ptr<Impl> self, std::shared_ptr<tcp::socket> sock) {
    self->client = sock;
    const std::uint64_t sess = ++self->session;
    ++self->session_count;
    self->hello_done = false;
    self->staged_target.reset();
    self->speed_mm_s = self->options.default_speed_mm_s;
    self->outgoing.clear();
    asio::co_spawn(self->executor, write_loop(self, sess, sock), asio::detached);
    proto::LineFramer framer;
    std::array<char, 256> buffer;
    std::vector<proto::LineFramer::Line> lines;
    std::string why;
    for (;;) {
      boost::system::error_code ec;
      std::size_t n = 0;
      {
        // The module's heartbeat: a silent client is a gone client.
        Deadline heartbeat(self->executor, self->options.heartbeat_timeout, [sock] {
          boost::system::error_code ignored;
          sock->close(ignored);
        });
        n = co_await sock->async_read_some(asio::buffer(buffer), asio::redirect_error(asio::use_awaitable, ec));
        if (heartbeat.expired()) why = "heartbeat timeout";
      }
      if (sess != self->session) co_return;
      if (ec) {
        if (why.empty()) why = ec == asio::error::eof ? "connection closed" : ec.message();
        break;
      }
      lines.clear();
      framer.feed(std::string_view(buffer.data(), n), lines);
      for (const auto& line : lines) {
        if (sess != self->session) co_return;
        self->handle_line(sess, line);
      }
    }
    self->end_session(sess, why);
  }

  static asio::awaitable<void> write_loop(std::shared_ptr<Impl> self, std::uint64_t sess,
                                          std::shared_ptr<tcp::socket> sock) {
    std::uniform_int_distribution<int> piece(1, 3);
    asio::steady_timer pause(self->executor);
    for (;;) {
      if (sess != self->session) co_return;
      if (self->outgoing.empty()) {
        boost::system::error_code ec;
        co_await self->out_signal.async_wait(asio::redirect_error(asio::use_awaitable, ec));
        continue;
      }
      boost::system::error_code ec;
      if (self->faults.merge_lines) {
        // Let more replies pile up so that several lines travel in one segment.
        pause.expires_after(kMergeWindow);
        co_await pause.async_wait(asio::redirect_error(asio::use_awaitable, ec));
        if (sess != self->session) co_return;
      }
      const std::string bytes = std::move(self->outgoing);
      self->outgoing.clear();
      if (self->faults.split_lines) {
        for (std::size_t at = 0; at < bytes.size() && !ec;) {
          const std::size_t len = std::min<std::size_t>(static_cast<std::size_t>(piece(self->rng)), bytes.size() - at);
          co_await asio::async_write(*sock, asio::buffer(bytes.data() + at, len),
                                     asio::redirect_error(asio::use_awaitable, ec));
          at += len;
          pause.expires_after(std::chrono::milliseconds(1));
          boost::system::error_code ignored;
          co_await pause.async_wait(asio::redirect_error(asio::use_awaitable, ignored));
        }
      } else {
        co_await asio::async_write(*sock, asio::buffer(bytes), asio::redirect_error(asio::use_awaitable, ec));
      }
      if (ec) {
        self->end_session(sess, "send failed: " + ec.message());
        co_return;
      }
    }
  }

  void handle_line(std::uint64_t sess, const proto::LineFramer::Line& line) {
    ++request_count;
    using abb::ErrorCode;
    if (line.too_long) return send(sess, proto::error_reply(0, ErrorCode::bad_request, "line too long"));
    if (line.bad_bytes) return send(sess, proto::error_reply(0, ErrorCode::bad_request, "bad bytes"));
    std::string error;
    const auto request = proto::parse_request(line.text, &error);
    if (!request) {
      if (error == "empty line") return;  // an operator pressing return in nc
      return send(sess, proto::error_reply(0, ErrorCode::bad_request, error));
    }
    if (faults.never_reply) return;
    const int id = request->id;
    const auto& cmd = request->command;
    const auto& args = request->args;
    auto bad = [&](const std::string& detail) { send(sess, proto::error_reply(id, ErrorCode::bad_request, detail)); };
    if (cmd.empty()) return bad("no command");
    if (cmd == "HELLO") {
      if (args.size() != 1) return bad("HELLO takes a version");
      const auto version = proto::parse_integer(args[0]);
      if (!version || *version != proto::kVersion)
        return send(sess, proto::error_reply(id, ErrorCode::version, "speaks 1"));
      hello_done = true;
      return send(sess, proto::hello_reply(id, options.limits.max_speed_mm_s, options.orientation_speed_deg_s));
    }
    if (!hello_done) return bad("hello first");
    if (cmd == "PING") return send(sess, proto::ok_reply(id));
    if (cmd == "POSE") return send(sess, proto::pose_reply(id, pose_now()));
    if (cmd == "JOINTS") {
      const auto joints = arm::irb120_joints(true_pose());
      return send(sess, proto::joints_reply(id, joints.value_or(abb::JointAngles{})));
    }
    if (cmd == "STOP") {
      if (is_moving) {
        send(sess, proto::error_reply(move_request_id, ErrorCode::motion, "stopped"));
        halt("STOP");
      }
      return send(sess, proto::ok_reply(id));
    }
    if (is_moving) return send(sess, proto::error_reply(id, ErrorCode::busy));
    if (cmd == "SPEED") {
      if (args.size() != 1) return bad("SPEED takes one number");
      const auto v = proto::parse_number(args[0]);
      if (!v) return bad("bad number 1");
      if (*v <= 0.0 || *v > options.limits.max_speed_mm_s) return send(sess, proto::error_reply(id, ErrorCode::speed_limit));
      speed_mm_s = *v;
      return send(sess, proto::ok_reply(id, proto::format_number(*v, 1)));
    }
    if (cmd == "TARGET") {
      if (args.size() != 7) return bad("TARGET takes 7 numbers");
      abb::FlangePose pose;
      for (std::size_t i = 0; i < 7; ++i) {
        const auto v = proto::parse_number(args[i]);
        if (!v) return bad("bad number " + std::to_string(i + 1));
        (i < 3 ? pose.position_mm[i] : pose.quaternion[i - 3]) = *v;
      }
      double norm2 = 0.0;
      for (double v : pose.quaternion) norm2 += v * v;
      if (std::abs(std::sqrt(norm2) - 1.0) > 1e-3) return bad("quaternion not unit");
      pose = abb::normalized(pose);
      if (!inside_box(pose)) return send(sess, proto::error_reply(id, ErrorCode::outside_workspace));
      staged_target = pose;
      return send(sess, proto::ok_reply(id));
    }
    if (cmd == "REACH") {
      if (!args.empty()) return bad("REACH takes no arguments");
      if (!staged_target) return bad("no target");
      if (!reachable(*staged_target)) return send(sess, proto::error_reply(id, ErrorCode::unreachable));
      return send(sess, proto::joints_reply(id, arm::irb120_joints(*staged_target).value_or(abb::JointAngles{})));
    }
    if (cmd == "MOVE") return start_move(sess, *request);
    return bad("unknown command");
  }

  void start_move(std::uint64_t sess, const proto::Request& request) {
    using abb::ErrorCode;
    const int id = request.id;
    const auto& args = request.args;
    if (args.empty() || args.size() > 2 || (args[0] != "L" && args[0] != "J" && args[0] != "l" && args[0] != "j"))
      return send(sess, proto::error_reply(id, ErrorCode::bad_request, "MOVE L|J [SPEED]"));
    if (!staged_target) return send(sess, proto::error_reply(id, ErrorCode::bad_request, "no target"));
    const abb::FlangePose target = *staged_target;
    staged_target.reset();  // a MOVE consumes its target, whatever the outcome
    double speed = speed_mm_s;
    if (args.size() == 2) {
      const auto v = proto::parse_number(args[1]);
      if (!v) return send(sess, proto::error_reply(id, ErrorCode::bad_request, "bad number 2"));
      speed = *v;
    }
    if (speed <= 0.0 || speed > options.limits.max_speed_mm_s) return send(sess, proto::error_reply(id, ErrorCode::speed_limit));
    if (!inside_box(target)) return send(sess, proto::error_reply(id, ErrorCode::outside_workspace));
    if (!reachable(target)) return send(sess, proto::error_reply(id, ErrorCode::unreachable));
    move_from = resting_pose;
    move_to = target;
    const double seconds = std::max(abb::distance_mm(move_from, move_to) / speed,
                                    abb::rotation_angle_deg(move_from.quaternion, move_to.quaternion) /
                                        options.orientation_speed_deg_s) /
                           std::max(1e-6, options.time_scale);
    move_duration = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    move_start = Clock::now();
    is_moving = true;
    was_stopped = false;
    why_stopped.clear();
    move_request_id = id;
    last_speed = speed;
    ++started;
    const std::uint64_t seq = ++move_seq;
    asio::co_spawn(executor, run_move(shared_from_this(), sess, seq), asio::detached);
  }

  static asio::awaitable<void> run_move(std::shared_ptr<Impl> self, std::uint64_t sess, std::uint64_t seq) {
    const bool drop = self->faults.drop_mid_move;
    self->move_timer.expires_after(drop ? self->move_duration / 2 : self->move_duration);
    boost::system::error_code ec;
    co_await self->move_timer.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    if (seq != self->move_seq || !self->is_moving) co_return;  // stopped meanwhile
    if (drop) {
      self->end_session(sess, "fault: dropped mid-move");
      co_return;
    }
    self->resting_pose = self->move_to;
    self->reported = arm::perturb(self->move_to, self->options.repeatability_mm, self->options.repeatability_deg,
                                  self->rng);
    self->is_moving = false;
    ++self->move_seq;
    ++self->completed;
    self->send(sess, proto::pose_reply(self->move_request_id, {self->reported, {0, 0, 0, 0}}));
  }

  void close() {
    closed = true;
    boost::system::error_code ignored;
    acceptor.close(ignored);
    end_session(session, "controller shut down");
  }
};

MockAbbController::MockAbbController(boost::asio::any_io_executor executor, MockAbbOptions options)
    : impl_(std::make_shared<Impl>(executor, std::move(options))) {
  const tcp::endpoint endpoint(asio::ip::make_address(impl_->options.bind_address), impl_->options.port);
  impl_->acceptor.open(endpoint.protocol());
  impl_->acceptor.set_option(tcp::acceptor::reuse_address(true));
  impl_->acceptor.bind(endpoint);
  impl_->acceptor.listen();
  asio::co_spawn(executor, Impl::accept_loop(impl_), asio::detached);
}

MockAbbController::~MockAbbController() { impl_->close(); }

std::uint16_t MockAbbController::port() const { return impl_->acceptor.local_endpoint().port(); }
void MockAbbController::set_faults(const MockAbbFaults& faults) { impl_->faults = faults; }
MockAbbFaults MockAbbController::faults() const { return impl_->faults; }
abb::FlangePose MockAbbController::true_pose() const { return impl_->true_pose(); }
abb::FlangePose MockAbbController::reported_pose() const { return impl_->pose_now().flange; }

void MockAbbController::set_true_pose(const abb::FlangePose& pose) {
  impl_->halt("teleported");
  impl_->resting_pose = abb::normalized(pose);
  impl_->reported = impl_->resting_pose;
}

bool MockAbbController::moving() const { return impl_->is_moving; }
bool MockAbbController::stopped() const { return impl_->was_stopped; }
std::string MockAbbController::stop_reason() const { return impl_->why_stopped; }
std::uint64_t MockAbbController::stops() const { return impl_->stop_count; }
std::uint64_t MockAbbController::moves_completed() const { return impl_->completed; }
std::uint64_t MockAbbController::moves_started() const { return impl_->started; }
bool MockAbbController::client_connected() const { return impl_->client != nullptr; }
std::uint64_t MockAbbController::sessions() const { return impl_->session_count; }
std::uint64_t MockAbbController::rejected_clients() const { return impl_->rejected; }
std::uint64_t MockAbbController::requests() const { return impl_->request_count; }
double MockAbbController::last_move_speed_mm_s() const { return impl_->last_speed; }

}  // namespace handeye::mock
