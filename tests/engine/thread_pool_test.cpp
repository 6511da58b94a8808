// The pose threads' pool: every index of [0, n) exactly once per parallel_for, in contiguous chunks,
// for any n and pool size, and reusable.
#include "engine/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

TEST(ThreadPool, EveryIndexOnceInContiguousChunks) {
  for (unsigned threads : {1u, 2u, 3u, 8u}) {
    cs::engine::ThreadPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (std::size_t n : {0u, 1u, 2u, 7u, 100u, 1001u}) {
      std::vector<std::atomic<int>> hits(n);
      std::mutex m;
      std::set<std::thread::id> ids;
      std::size_t chunks = 0;
      pool.parallel_for(n, [&](std::size_t b, std::size_t e) {
        EXPECT_LE(b, e);
        EXPECT_LE(e, n);
        for (std::size_t i = b; i < e; ++i) hits[i]++;
        std::lock_guard<std::mutex> g(m);
        ids.insert(std::this_thread::get_id());
        ++chunks;
      });
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "index " << i << " of " << n << ", " << threads << " threads";
      EXPECT_LE(chunks, std::max<std::size_t>(1, threads));
      EXPECT_LE(ids.size(), std::size_t(threads));
    }
  }
}

TEST(ThreadPool, ReusedManyTimesAndTheCallerTakesTheFirstChunk) {
  cs::engine::ThreadPool pool(4);
  std::atomic<long> sum{0};
  const auto caller = std::this_thread::get_id();
  for (int round = 0; round < 200; ++round) {
    std::atomic<bool> caller_had_zero{false};
    pool.parallel_for(64, [&](std::size_t b, std::size_t e) {
      if (b == 0 && std::this_thread::get_id() == caller) caller_had_zero = true;
      for (std::size_t i = b; i < e; ++i) sum += long(i);
    });
    EXPECT_TRUE(caller_had_zero.load());
  }
  EXPECT_EQ(sum.load(), 200L * (63 * 64 / 2));
}
