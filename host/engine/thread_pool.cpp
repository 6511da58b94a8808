#include "engine/thread_pool.h"

#include <stdexcept>
#include <string>
#include <system_error>

namespace cs::engine {

ThreadPool::ThreadPool(unsigned threads) {
  try {
    for (unsigned i = 1; i < std::max(1u, threads); ++i) workers_.emplace_back([this, i] { loop(i); });
  } catch (const std::system_error& e) {
    // The system would not start another thread: the ones started end, and the caller is told.
    const std::size_t started = workers_.size() + 1;
    stop_all();
    throw std::runtime_error("could not start " + std::to_string(threads) + " threads (" + std::to_string(started) + " started): " + e.what() +
                             "; ask for fewer (ServiceOptions::threads)");
  }
}

ThreadPool::~ThreadPool() { stop_all(); }

void ThreadPool::stop_all() {
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& t : workers_) t.join();
  workers_.clear();
}

void ThreadPool::parallel_for(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn) {
  const std::size_t parts = size();
  if (n == 0) return;
  if (parts == 1 || n == 1) {
    fn(0, n);
    return;
  }
  {
    std::lock_guard<std::mutex> l(m_);
    job_ = &fn;
    n_ = n;
    pending_ = unsigned(workers_.size());
    ++generation_;
  }
  start_.notify_all();
  fn(0, n / parts);
  std::unique_lock<std::mutex> l(m_);
  done_.wait(l, [this] { return pending_ == 0; });
  job_ = nullptr;
}

void ThreadPool::loop(unsigned id) {
  unsigned seen = 0;
  for (;;) {
    std::unique_lock<std::mutex> l(m_);
    start_.wait(l, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    const auto* job = job_;
    const std::size_t n = n_, parts = size();
    l.unlock();
    const std::size_t b = n * id / parts, e = n * (id + 1) / parts;
    if (b < e) (*job)(b, e);
    l.lock();
    if (--pending_ == 0) done_.notify_all();
  }
}

}  // namespace cs::engine
