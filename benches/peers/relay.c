/* The latency bench's floor: the bytes that arrive on one pty go out on another, as fast as
 * a C program can pass them on (blocking reads, raw mode, no parsing). The bench compiles it
 * with the system's C compiler into target/peers/ and measures it over the same bytes as the
 * program: from the access point's pty to the robot's.
 *
 *   relay IN_PTY OUT_PTY
 */
#include <fcntl.h>
#include <stdio.h>
#include <termios.h>
#include <unistd.h>

static int open_raw(const char *path) {
    int fd = open(path, O_RDWR | O_NOCTTY);
    if (fd < 0) {
        perror(path);
        return -1;
    }
    struct termios t;
    if (tcgetattr(fd, &t) == 0) {
        cfmakeraw(&t);
        t.c_cc[VMIN] = 1;
        t.c_cc[VTIME] = 0;
        tcsetattr(fd, TCSANOW, &t);
    }
    return fd;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: relay IN_PTY OUT_PTY\n");
        return 2;
    }
    int in = open_raw(argv[1]);
    int out = open_raw(argv[2]);
    if (in < 0 || out < 0) {
        return 1;
    }
    char buf[4096];
    for (;;) {
        ssize_t n = read(in, buf, sizeof buf);
        if (n <= 0) {
            return 0;
        }
        for (ssize_t done = 0; done < n;) {
            ssize_t w = write(out, buf + done, (size_t)(n - done));
            if (w <= 0) {
                return 0;
            }
            done += w;
        }
    }
}
