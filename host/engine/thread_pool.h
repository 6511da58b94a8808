// A small persistent pool for pose evaluation: threads are started once, each parallel_for splits
// [0, n) into contiguous chunks, one per thread, and blocks until all are done.
#pragma once

#include <algorithm>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace cs::engine {

class ThreadPool {
 public:
  explicit ThreadPool(unsigned threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  unsigned size() const { return unsigned(workers_.size()) + 1; }
  // fn(begin, end) on chunks of [0, n); the calling thread takes the first chunk.
  void parallel_for(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn);

 private:
  void loop(unsigned id);
  void stop_all();  // ends and joins every worker
  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable start_, done_;
  const std::function<void(std::size_t, std::size_t)>* job_{nullptr};
  std::size_t n_{0};
  unsigned generation_{0}, pending_{0};
  bool stop_{false};
};

}  // namespace cs::engine
