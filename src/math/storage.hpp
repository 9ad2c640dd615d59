// Per-step buffers sized by contact counts, grown geometrically.
//
// std::vector::resize and assign allocate exactly what they are asked for, so a buffer sized to
// each step's contact count reallocates at every new high, and a jostling pile meets a new high in
// one buffer or another in many of its steps. These reserve half as much again (at least twice the
// old capacity, and at least 256 bytes) whenever the buffer must grow: a few reallocations per run.
#pragma once

#include <algorithm>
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
template <class T>
T& thread_scratch(std::ptrdiff_t size) {
  thread_local std::unordered_map<std::ptrdiff_t, T> sets;
  return sets[size];
}

}  // namespace toonfem::detail
