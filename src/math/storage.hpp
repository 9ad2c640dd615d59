// Per-step buffers sized by contact counts, grown geometrically.
//
// std::vector::resize and assign allocate exactly what they are asked for, so a buffer sized to
// each step's contact count reallocates at every new high, and a jostling pile meets a new high in
// one buffer or another in many of its steps. These reserve half as much again (at least twice the
// old capacity, and at least 256 bytes) whenever the buffer must grow: a few reallocations per run.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <unordered_map>
#include <vector>

namespace toonfem::detail {

/// The least a buffer grows to: a few cache lines (32 doubles), so the small per-body buffers of
/// a pile's balls (a dozen contacts each) do not grow through 1, 2, 4, … as its contacts come.
template <class T>
inline constexpr std::size_t kFirstRoom = std::max<std::size_t>(1, 256 / sizeof(T));

template <class T, class A>
void reserve_room(std::vector<T, A>& v, std::size_t n) {
  if (n > v.capacity()) v.reserve(std::max({n + n / 2, 2 * v.capacity(), kFirstRoom<T>}));
}
template <class T, class A>
void resize_with_room(std::vector<T, A>& v, std::size_t n) {
  reserve_room(v, n);
  v.resize(n);
}
template <class T, class A>
void assign_with_room(std::vector<T, A>& v, std::size_t n, const T& value) {
  reserve_room(v, n);
  v.assign(n, value);
}

/// The calling thread's scratch of type T for vectors of `size` entries, made on first use and
/// kept for the thread's life. For scratch that no call leaves anything in: the world steps its
/// bodies in parallel, so a body needs such buffers only while one of its calls runs, and one set
/// per thread and size (bodies of one rest model share a size) replaces one per body (a 1000-ball
/// pile held 10 MB of them). Keyed by size so that bodies of different sizes stepped in turn on
/// one thread do not resize (reallocate) each other's buffers. T is a type of the caller's own (a
/// struct of its buffers): two callers asking for the same T and size get the same object, so a
/// shared type such as VecX would let a nested call overwrite its caller's scratch.
/// The first few sizes a thread meets live in place, so that a thread's first use of a kind of
/// scratch allocates only the buffers themselves (a pile's worker thread may first reach a code
/// path late in a run, when its steps are expected to allocate next to nothing).
template <class T>
T& thread_scratch(std::ptrdiff_t size) {
  constexpr int kInPlace = 4;
  struct Sets {
    std::array<std::ptrdiff_t, kInPlace> size;
    std::array<T, kInPlace> in_place;
    std::unordered_map<std::ptrdiff_t, T> more;
    Sets() { size.fill(-1); }
  };
  thread_local Sets sets;
  for (int k = 0; k < kInPlace; ++k) {
    if (sets.size[k] == size) return sets.in_place[k];
    if (sets.size[k] < 0) {
      sets.size[k] = size;
      return sets.in_place[k];
    }
  }
  return sets.more[size];
}

}  // namespace toonfem::detail
