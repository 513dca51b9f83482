/* A machine that fails for one process tree only (LD_PRELOAD), for the tests of
 * tests/test_machine_faults.py. Nothing of the machine itself is changed.
 *
 * The wall clock: CLOCK_REALTIME (clock_gettime, gettimeofday, time) is shifted by the int64
 * nanoseconds at byte 0 of the file FAULTSHIM_FILE, mapped shared, so that a test steps the
 * clock of every process of the tree at once by writing there. CLOCK_MONOTONIC is left alone,
 * as a real step leaves it. A wait until a CLOCK_REALTIME deadline (pthread_cond_timedwait,
 * sem_timedwait, clock_nanosleep with TIMER_ABSTIME) is cut into short real waits that each
 * look at the shifted clock again, so that a step during a wait moves its end as a real step
 * does: back an hour, and the wait lasts an hour longer.
 *
 * A read-only disk: while the int64 at byte 8 of that file is not 0, everything that would
 * change a file under the folder FAULTSHIM_READONLY fails with EROFS, as after the kernel
 * remounted its filesystem read-only: opening for writing, writing to a file already open,
 * making, renaming and removing. (A real `mount -o remount,ro` is refused while files are
 * open for writing.)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <semaphore.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/time.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

static volatile const int64_t *shared; /* [0] clock offset (ns), [1] read-only while != 0 */
static const char *prefix;
static size_t prefix_len;

#define REAL(name) \
  static __typeof__(name) *real_##name; \
  if (real_##name == NULL) real_##name = (__typeof__(name) *)dlsym(RTLD_NEXT, #name)

__attribute__((constructor)) static void faultshim_init(void) {
  prefix = getenv("FAULTSHIM_READONLY");
  prefix_len = prefix != NULL ? strlen(prefix) : 0;
  const char *path = getenv("FAULTSHIM_FILE");
  if (path == NULL) return;
  int fd = (int)syscall(SYS_openat, AT_FDCWD, path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  void *p = mmap(NULL, 2 * sizeof(int64_t), PROT_READ, MAP_SHARED, fd, 0);
  close(fd);
  if (p != MAP_FAILED) shared = p;
}

/* --- the clock ------------------------------------------------------------------------ */

int clock_gettime(clockid_t id, struct timespec *ts) {
  REAL(clock_gettime);
  int r = real_clock_gettime(id, ts);
  if (r != 0 || shared == NULL || (id != CLOCK_REALTIME && id != CLOCK_REALTIME_COARSE))
    return r;
  int64_t ns = (int64_t)ts->tv_sec * 1000000000 + ts->tv_nsec + shared[0];
  ts->tv_sec = ns / 1000000000;
  ts->tv_nsec = ns % 1000000000;
  if (ts->tv_nsec < 0) {
    ts->tv_nsec += 1000000000;
    ts->tv_sec -= 1;
  }
  return 0;
}

int gettimeofday(struct timeval *tv, void *tz) {
  (void)tz;
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  tv->tv_sec = ts.tv_sec;
  tv->tv_usec = ts.tv_nsec / 1000;
  return 0;
}

time_t time(time_t *t) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  if (t != NULL) *t = ts.tv_sec;
  return ts.tv_sec;
}

/* Waits until an absolute CLOCK_REALTIME deadline, on the shifted clock. */

#define SLICE_NS 20000000 /* 20 ms: how late a wait sees a step */

static int64_t ns_of(const struct timespec *ts) {
  return (int64_t)ts->tv_sec * 1000000000 + ts->tv_nsec;
}

static struct timespec slice_end(const struct timespec *deadline) {
  /* the real deadline of the next slice: the shifted deadline or one slice on, sooner */
  struct timespec now;
  REAL(clock_gettime);
  real_clock_gettime(CLOCK_REALTIME, &now);
  int64_t left = ns_of(deadline) - (shared != NULL ? shared[0] : 0) - ns_of(&now);
  int64_t end = ns_of(&now) + (left < SLICE_NS ? (left > 0 ? left : 0) : SLICE_NS);
  struct timespec out = {end / 1000000000, end % 1000000000};
  return out;
}

static int passed(const struct timespec *deadline) {
  struct timespec now;
  clock_gettime(CLOCK_REALTIME, &now);
  return ns_of(&now) >= ns_of(deadline);
}

int pthread_cond_timedwait(pthread_cond_t *cond, pthread_mutex_t *mutex,
                           const struct timespec *deadline) {
  REAL(pthread_cond_timedwait);
  if (shared == NULL) return real_pthread_cond_timedwait(cond, mutex, deadline);
  for (;;) {
    struct timespec end = slice_end(deadline);
    int r = real_pthread_cond_timedwait(cond, mutex, &end);
    if (r != ETIMEDOUT) return r;
    if (passed(deadline)) return ETIMEDOUT;
  }
}

int sem_timedwait(sem_t *sem, const struct timespec *deadline) {
  REAL(sem_timedwait);
  if (shared == NULL) return real_sem_timedwait(sem, deadline);
  for (;;) {
    struct timespec end = slice_end(deadline);
    int r = real_sem_timedwait(sem, &end);
    if (r == 0 || errno != ETIMEDOUT) return r;
    if (passed(deadline)) return -1;
  }
}

int clock_nanosleep(clockid_t id, int flags, const struct timespec *request,
                    struct timespec *remain) {
  REAL(clock_nanosleep);
  if (shared == NULL || id != CLOCK_REALTIME || !(flags & TIMER_ABSTIME))
    return real_clock_nanosleep(id, flags, request, remain);
  for (;;) {
    struct timespec end = slice_end(request);
    int r = real_clock_nanosleep(CLOCK_REALTIME, TIMER_ABSTIME, &end, NULL);
    if (r != 0) return r;
    if (passed(request)) return 0;
  }
}

/* --- the read-only disk ----------------------------------------------------------------- */

static int readonly(void) { return shared != NULL && prefix_len > 0 && shared[1] != 0; }

static int under(const char *path) {
  char full[PATH_MAX];
  if (path == NULL) return 0;
  if (path[0] != '/') {
    if (getcwd(full, sizeof full) == NULL) return 0;
    size_t n = strlen(full);
    snprintf(full + n, sizeof full - n, "/%s", path);
    path = full;
  }
  return strncmp(path, prefix, prefix_len) == 0 &&
         (path[prefix_len] == '/' || path[prefix_len] == '\0');
}

static int fd_under(int fd) {
  char link[64], target[PATH_MAX];
  snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  ssize_t n = readlink(link, target, sizeof target - 1);
  if (n <= 0) return 0;
  target[n] = '\0';
  return under(target);
}

#define REFUSE_PATH(path) \
  if (readonly() && under(path)) { errno = EROFS; return -1; }
#define REFUSE_FD(fd) \
  if (readonly() && fd_under(fd)) { errno = EROFS; return -1; }
#define WRITING(flags) (((flags) & (O_WRONLY | O_RDWR | O_CREAT | O_TRUNC)) != 0)

static mode_t mode_of(int flags, va_list ap) {
  return (flags & (O_CREAT | O_TMPFILE)) ? (mode_t)va_arg(ap, int) : 0;
}

int open(const char *path, int flags, ...) {
  REAL(open);
  va_list ap;
  va_start(ap, flags);
  mode_t mode = mode_of(flags, ap);
  va_end(ap);
  if (WRITING(flags)) REFUSE_PATH(path);
  return real_open(path, flags, mode);
}

int open64(const char *path, int flags, ...) {
  REAL(open64);
  va_list ap;
  va_start(ap, flags);
  mode_t mode = mode_of(flags, ap);
  va_end(ap);
  if (WRITING(flags)) REFUSE_PATH(path);
  return real_open64(path, flags, mode);
}

int openat(int dirfd, const char *path, int flags, ...) {
  REAL(openat);
  va_list ap;
  va_start(ap, flags);
  mode_t mode = mode_of(flags, ap);
  va_end(ap);
  if (WRITING(flags) && (path[0] == '/' || dirfd == AT_FDCWD)) REFUSE_PATH(path);
  return real_openat(dirfd, path, flags, mode);
}

int openat64(int dirfd, const char *path, int flags, ...) {
  REAL(openat64);
  va_list ap;
  va_start(ap, flags);
  mode_t mode = mode_of(flags, ap);
  va_end(ap);
  if (WRITING(flags) && (path[0] == '/' || dirfd == AT_FDCWD)) REFUSE_PATH(path);
  return real_openat64(dirfd, path, flags, mode);
}

ssize_t write(int fd, const void *buf, size_t count) {
  REAL(write);
  REFUSE_FD(fd);
  return real_write(fd, buf, count);
}

ssize_t pwrite(int fd, const void *buf, size_t count, off_t offset) {
  REAL(pwrite);
  REFUSE_FD(fd);
  return real_pwrite(fd, buf, count, offset);
}

ssize_t pwrite64(int fd, const void *buf, size_t count, off64_t offset) {
  REAL(pwrite64);
  REFUSE_FD(fd);
  return real_pwrite64(fd, buf, count, offset);
}

ssize_t writev(int fd, const struct iovec *iov, int count) {
  REAL(writev);
  REFUSE_FD(fd);
  return real_writev(fd, iov, count);
}

int ftruncate(int fd, off_t length) {
  REAL(ftruncate);
  REFUSE_FD(fd);
  return real_ftruncate(fd, length);
}

int posix_fallocate(int fd, off_t offset, off_t len) {
  REAL(posix_fallocate);
  if (readonly() && fd_under(fd)) return EROFS;
  return real_posix_fallocate(fd, offset, len);
}

int rename(const char *from, const char *to) {
  REAL(rename);
  REFUSE_PATH(from);
  REFUSE_PATH(to);
  return real_rename(from, to);
}

int renameat(int fromfd, const char *from, int tofd, const char *to) {
  REAL(renameat);
  REFUSE_PATH(from);
  REFUSE_PATH(to);
  return real_renameat(fromfd, from, tofd, to);
}

int unlink(const char *path) {
  REAL(unlink);
  REFUSE_PATH(path);
  return real_unlink(path);
}

int unlinkat(int dirfd, const char *path, int flags) {
  REAL(unlinkat);
  REFUSE_PATH(path);
  return real_unlinkat(dirfd, path, flags);
}

int mkdir(const char *path, mode_t mode) {
  REAL(mkdir);
  REFUSE_PATH(path);
  return real_mkdir(path, mode);
}

int rmdir(const char *path) {
  REAL(rmdir);
  REFUSE_PATH(path);
  return real_rmdir(path);
}

int symlink(const char *target, const char *path) {
  REAL(symlink);
  REFUSE_PATH(path);
  return real_symlink(target, path);
}
