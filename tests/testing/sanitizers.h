// Whether this test binary was built with a sanitizer (scripts/sanitize.sh
// address or thread). ASan and TSan reserve terabytes of address
// space for their shadow, so an RLIMIT_AS cap stops a sanitized process from
// starting, and resident memory counts their shadow and quarantine.
#ifndef NFDT_TESTS_TESTING_SANITIZERS_H_
#define NFDT_TESTS_TESTING_SANITIZERS_H_

namespace nfdt::testing {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif
#else
inline constexpr bool kSanitized = false;
#endif

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_TESTING_SANITIZERS_H_
