#pragma once
// Counts heap allocations made by this process: include in exactly one translation unit of an
// executable (it replaces the global operator new). Used to prove hot loops allocate nothing.
#include <atomic>
#include <cstdlib>
#include <new>

namespace pkmx::test {
inline std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t size) {
  pkmx::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
