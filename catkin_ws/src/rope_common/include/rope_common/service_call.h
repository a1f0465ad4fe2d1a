// A ROS service call that gives up after a bound of wall time. roscpp's call blocks until the
// server answers: a server that hangs (stopped with SIGSTOP, deadlocked) would hold the caller for
// ever, and with /use_sim_time a stopped simulator stops the ROS clock too, so the bound is wall
// time.
#pragma once

#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include <ros/ros.h>

namespace rope_common {

/// Calls `name` with `srv` (its response filled in on success) and returns "" when the server
/// answered, else why not: not there (not advertised now: the caller decides whether to wait and
/// try again), no answer within `timeout_s` of wall time, or the call failed (the server died or
/// its handler returned false).
/// Each call makes a new connection, so a restarted server is found on the next call. The call
/// runs on a thread of its own; on a timeout its connection is dropped, which ends that thread's
/// call too.
template <typename Service>
std::string callService(ros::NodeHandle& nh, const std::string& name, Service& srv,
                        double timeout_s) {
  const std::string resolved = nh.resolveName(name);
  std::ostringstream bound;
  bound << timeout_s;
  if (!ros::service::exists(resolved, false)) return "the service " + resolved + " is not there";
  struct Shared {
    std::mutex mutex;
    std::condition_variable done_condition;
    bool done = false, ok = false;
    Service srv;
  };
  auto shared = std::make_shared<Shared>();
  shared->srv = srv;
  // Persistent, so that shutdown() can drop the connection of a call in progress.
  auto client = std::make_shared<ros::ServiceClient>(nh.serviceClient<Service>(resolved, true));
  std::thread([shared, client] {
    const bool ok = client->call(shared->srv);
    std::lock_guard<std::mutex> lock(shared->mutex);
    shared->ok = ok;
    shared->done = true;
    shared->done_condition.notify_all();
  }).detach();
  std::unique_lock<std::mutex> lock(shared->mutex);
  const auto wait = std::chrono::duration<double>(timeout_s);
  if (!shared->done_condition.wait_for(lock, wait, [&] { return shared->done; })) {
    lock.unlock();
    client->shutdown();
    return "the service " + resolved + " did not answer within " + bound.str() + " s of wall time";
  }
  if (!shared->ok) return "the service " + resolved + " did not answer (the call failed)";
  srv = shared->srv;
  return "";
}

}  // namespace rope_common
