/* LD_PRELOAD shim for tests/can/test_canplay.py: a fake CAN socket for canplay (the machines
 * that run the host tests have no CAN in their kernel). socket() gives an fd
 * on /dev/null; ioctl/setsockopt/bind succeed on it; recvmsg finds nothing; write() of a frame
 * succeeds FAKECAN_OK times (default 3), then fails with ENETDOWN (the interface went down). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>
static int fake_fd = -1, writes;
int socket(int d, int t, int p) { (void)d; (void)t; (void)p; fake_fd = open("/dev/null", O_RDWR); return fake_fd; }
int setsockopt(int fd, int l, int o, const void *v, socklen_t n)
{ static int (*real)(int, int, int, const void *, socklen_t); if (fd == fake_fd) return 0;
  if (!real) real = dlsym(RTLD_NEXT, "setsockopt"); return real(fd, l, o, v, n); }
int bind(int fd, const struct sockaddr *a, socklen_t n) { (void)a; (void)n; return fd == fake_fd ? 0 : -1; }
int ioctl(int fd, unsigned long req, ...) { (void)req; if (fd == fake_fd) return 0; errno = ENOTTY; return -1; }
ssize_t recvmsg(int fd, struct msghdr *m, int f) { (void)fd; (void)m; (void)f; errno = EAGAIN; return -1; }
ssize_t write(int fd, const void *b, size_t n)
{
    static ssize_t (*real)(int, const void *, size_t);
    if (!real) real = dlsym(RTLD_NEXT, "write");
    if (fd == fake_fd) {
        const char *ok = getenv("FAKECAN_OK");
        if (writes++ >= (ok ? atoi(ok) : 3)) { errno = ENETDOWN; return -1; }
        return (ssize_t)n;
    }
    return real(fd, b, n);
}
