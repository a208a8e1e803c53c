#pragma once
// UninitVector<T>: a std::vector whose resize() leaves new elements default-initialised -- for bytes
// and numbers, not written at all -- instead of zeroing them. For buffers that are written in
// full right after they are sized (decoded images, stored sample records, blocks): zeroing them
// first cost preprocessing ~1.7 GB of memset for 169 views of 512x512 (2.5 % of its CPU time).
// The allocator only changes construct() without arguments (C++17 [allocator.requirements]:
// vector value-initialises new elements through allocator_traits::construct(a, p)).
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace smoe {

template <typename T, typename Base = std::allocator<T>>
struct DefaultInitAllocator : Base {
  template <typename U>
  struct rebind {
    using other = DefaultInitAllocator<U, typename std::allocator_traits<Base>::template rebind_alloc<U>>;
  };
  using Base::Base;
  DefaultInitAllocator() = default;
  template <typename U, typename B>
  DefaultInitAllocator(const DefaultInitAllocator<U, B>& o) noexcept : Base(static_cast<const B&>(o)) {}

  template <typename U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible<U>::value) {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    std::allocator_traits<Base>::construct(static_cast<Base&>(*this), p, std::forward<Args>(args)...);
  }
};

template <typename T>
using UninitVector = std::vector<T, DefaultInitAllocator<T>>;

}  // namespace smoe
