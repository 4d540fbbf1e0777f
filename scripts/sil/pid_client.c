/* A reference flight computer over UDP in C (mpbft_mj.sil's lockstep link): the bench's PID.
 *
 *     cc -O2 -ffp-contract=off -o pid_client scripts/sil/pid_client.c -lm && ./pid_client 127.0.0.1:5600
 *
 * (-ffp-contract=off: no fused multiply-adds, so the arithmetic is the bench's, bit for bit.)
 *
 *     ./pid_client 127.0.0.1:5600 --serve   # flight after flight (robustness sets, Monte Carlo)
 *
 * Says hello, answers every state packet with the PID's command for that frame, exits 0 when the
 * bench ends the flight; with --serve it says hello again for the next flight instead, until the
 * bench is quiet for 60 s. The packets are the little-endian structs of mpbft_mj/sil.py (read and
 * written field by field with memcpy, so the host's struct padding does not matter). The gains are
 * the paper's; the difference equations are those of mpbft_mj.controller.PID (exact ZOH form).
 * Needs only the C library (and libm for expm1).
 */
#include <arpa/inet.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#define STATE_MAGIC 0x4D504253u
#define COMMAND_MAGIC 0x4D504243u
#define STATE_SIZE (4 + 4 + 8 + 9 * 8)
#define COMMAND_SIZE (4 + 4 + 8 + 4 * 8)

static const double KP = 12.5, KI = 0.08, KD = 5.2, TAU = 0.05;

static void put_command(unsigned char *p, uint32_t flags, uint64_t frame, double u) {
    uint32_t magic = COMMAND_MAGIC;
    double zero = 0.0, thrust = NAN;
    memcpy(p, &magic, 4); memcpy(p + 4, &flags, 4); memcpy(p + 8, &frame, 8);
    memcpy(p + 16, &u, 8); memcpy(p + 24, &zero, 8); memcpy(p + 32, &zero, 8); memcpy(p + 40, &thrust, 8);
}

/* One flight: hello (repeated every 200 ms until the first state packet, for up to 60 s), then
 * the PID for every state packet until the bench's end-of-flight packet. Returns 0 at the end of
 * the flight, 1 when the bench went quiet. */
static int fly_one(int fd, const struct sockaddr_in *bench) {
    unsigned char out[COMMAND_SIZE], hello[COMMAND_SIZE], in[512];
    struct timeval hello_tv = {0, 200000}, tv = {60, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &hello_tv, sizeof hello_tv);
    put_command(hello, 2u, 0, 0.0); /* flags bit 1: hello */
    sendto(fd, hello, COMMAND_SIZE, 0, (const struct sockaddr *)bench, sizeof *bench);
    double integral = 0.0, filtered = 0.0, e_prev = 0.0, t_prev = 0.0, alpha = 0.0, dt_cached = -1.0;
    int first = 1, tries = 0;
    for (;;) {
        ssize_t n = recv(fd, in, sizeof in, 0);
        if (n < 0 && first && ++tries < 300) {
            sendto(fd, hello, COMMAND_SIZE, 0, (const struct sockaddr *)bench, sizeof *bench);
            continue;
        }
        if (n < 0) { fprintf(stderr, "pid_client: the bench went quiet\n"); return 1; }
        setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        if (n != STATE_SIZE) continue;
        uint32_t magic, flags; uint64_t frame; double t, theta, ref;
        memcpy(&magic, in, 4); memcpy(&flags, in + 4, 4); memcpy(&frame, in + 8, 8);
        memcpy(&t, in + 16, 8); memcpy(&theta, in + 24, 8); memcpy(&ref, in + 40, 8);
        if (magic != STATE_MAGIC) continue;
        if (flags & 1u) return 0;
        double e = ref - theta;
        if (first) { filtered = e; first = 0; }
        else {
            double dt = t - t_prev;
            if (dt != dt_cached) { dt_cached = dt; alpha = -expm1(-dt / TAU); }
            integral = integral + dt * e_prev;
            filtered = filtered + alpha * (e_prev - filtered);
        }
        t_prev = t; e_prev = e;
        double u = KP * e + KI * integral + KD * (e - filtered) / TAU;
        put_command(out, 0u, frame, u);
        sendto(fd, out, COMMAND_SIZE, 0, (const struct sockaddr *)bench, sizeof *bench);
    }
}

int main(int argc, char **argv) {
    int serve = argc == 3 && strcmp(argv[2], "--serve") == 0;
    if ((argc != 2 && !serve) || !strchr(argv[1], ':')) {
        fprintf(stderr, "usage: pid_client HOST:PORT [--serve]\n");
        return 2;
    }
    char host[256]; strncpy(host, argv[1], sizeof host - 1); host[sizeof host - 1] = 0;
    char *colon = strrchr(host, ':'); *colon = 0; int port = atoi(colon + 1);
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in bench; memset(&bench, 0, sizeof bench);
    bench.sin_family = AF_INET; bench.sin_port = htons((uint16_t)port);
    if (inet_pton(AF_INET, host, &bench.sin_addr) != 1) { fprintf(stderr, "pid_client: bad host %s\n", host); return 2; }
    for (;;) {
        int code = fly_one(fd, &bench);
        /* serving: hello again for the next flight; the bench gone quiet is the end */
        if (!serve) return code;
        if (code != 0) return 0;
    }
}
