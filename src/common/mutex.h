// Mutex, MutexLock and Notification: absl's, telling ThreadSanitizer about the order they
// create. Debian's libabsl is not built with TSan, so without these notes every hand-off through
// an hivt::Mutex or hivt::Notification would be reported as a race. Outside TSan builds they
// compile to the absl calls alone.
#pragma once

#include <absl/base/thread_annotations.h>
#include <absl/synchronization/mutex.h>
#include <absl/synchronization/notification.h>
#include <absl/time/time.h>

#if defined(__SANITIZE_THREAD__)
#define HIVT_TSAN_ANNOTATIONS 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define HIVT_TSAN_ANNOTATIONS 1
#endif
#endif

#ifdef HIVT_TSAN_ANNOTATIONS
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace hivt {
namespace sync_internal {

// Everything `address` saw released is visible after this.
inline void Acquired(const void* address) {
#ifdef HIVT_TSAN_ANNOTATIONS
  __tsan_acquire(const_cast<void*>(address));
#else
  (void)address;
#endif
}

inline void Released(const void* address) {
#ifdef HIVT_TSAN_ANNOTATIONS
  __tsan_release(const_cast<void*>(address));
#else
  (void)address;
#endif
}

}  // namespace sync_internal

class ABSL_LOCKABLE Mutex {
 public:
  void Lock() ABSL_EXCLUSIVE_LOCK_FUNCTION() {
    mu_.Lock();
    sync_internal::Acquired(this);
  }
  void Unlock() ABSL_UNLOCK_FUNCTION() {
    sync_internal::Released(this);
    mu_.Unlock();
  }
  // absl::Mutex::Await and friends, for a predicate `ready` of the guarded state. The lock is
  // given up while waiting and held again after; absl evaluates `ready` under the lock, on the
  // waiting thread or on the one unlocking, so each evaluation is noted as holding it.
  template <typename Predicate>
  void Await(const Predicate& ready) ABSL_EXCLUSIVE_LOCKS_REQUIRED(this) {
    const Noted<Predicate> noted{this, &ready};
    const absl::Condition condition(&noted);  // before the release: the unlocker reads it
    sync_internal::Released(this);
    mu_.Await(condition);
    sync_internal::Acquired(this);
  }
  template <typename Predicate>
  bool AwaitWithDeadline(const Predicate& ready, absl::Time deadline)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(this) {
    const Noted<Predicate> noted{this, &ready};
    const absl::Condition condition(&noted);
    sync_internal::Released(this);
    const bool met = mu_.AwaitWithDeadline(condition, deadline);
    sync_internal::Acquired(this);
    return met;
  }
  void AssertHeld() const ABSL_ASSERT_EXCLUSIVE_LOCK() { mu_.AssertHeld(); }

 private:
  template <typename Predicate>
  struct Noted {
    // absl may give the lock up again right after a false answer, so the read is released too.
    bool operator()() const {
      sync_internal::Acquired(mutex);
      const bool met = (*ready)();
      sync_internal::Released(mutex);
      return met;
    }
    const Mutex* mutex;
    const Predicate* ready;
  };

  absl::Mutex mu_;
};

class ABSL_SCOPED_LOCKABLE MutexLock {
 public:
  explicit MutexLock(Mutex* mu) ABSL_EXCLUSIVE_LOCK_FUNCTION(mu) : mu_(mu) { mu_->Lock(); }
  ~MutexLock() ABSL_UNLOCK_FUNCTION() { mu_->Unlock(); }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

 private:
  Mutex* const mu_;
};

class Notification {
 public:
  void Notify() {
    sync_internal::Released(this);
    notification_.Notify();
  }
  bool HasBeenNotified() const {
    const bool notified = notification_.HasBeenNotified();
    if (notified) sync_internal::Acquired(this);
    return notified;
  }
  void WaitForNotification() const {
    notification_.WaitForNotification();
    sync_internal::Acquired(this);
  }
  bool WaitForNotificationWithTimeout(absl::Duration timeout) const {
    const bool notified = notification_.WaitForNotificationWithTimeout(timeout);
    if (notified) sync_internal::Acquired(this);
    return notified;
  }
  bool WaitForNotificationWithDeadline(absl::Time deadline) const {
    const bool notified = notification_.WaitForNotificationWithDeadline(deadline);
    if (notified) sync_internal::Acquired(this);
    return notified;
  }

 private:
  absl::Notification notification_;
};

}  // namespace hivt
