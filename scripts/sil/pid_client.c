/* A reference flight computer over UDP in C (mpbft_mj.sil's lockstep link): the bench's PID.
 *
 *     cc -O2 -ffp-contract=off -o pid_client scripts/sil/pid_client.c -lm && ./pid_client 127.0.0.1:5600
 *
 * (-ffp-contract=off: no fused multiply-adds, so the arithmetic is the bench's, bit for bit.)
 *
 *     ./pid_client 127.0.0.1:5600 --serve   # flight after flight (robustness sets, Monte Carlo)
 *
 * Speaks protocol version 2 (README: Software in the loop): says hello until the bench's session
 * packet comes (the flight's identity, vehicle, control period), answers every state packet with
 * the PID's command for that frame, exits 0 when the bench's last packet ends the flight; with
 * --serve it says hello again for the next flight instead (each with a new flight_id), until the
 * bench is quiet for 60 s. The thrust is left to the bench (NaN); a flight that hands the throttle
 * to the flight computer (session throttle 1) is refused: this client has no throttle law. The packets are the little-endian structs of mpbft_mj/sil.py (read and
 * written field by field with memcpy, so the host's struct padding does not matter). The gains are
 * the paper's; the difference equations are those of mpbft_mj.controller.PID (exact ZOH form).
 * A 6-DOF bench sends the longer 6-DOF state packet (its own magic): the client then flies three
 * such PIDs, pitch and yaw with the paper's gains, roll to a torque with the roll gains (Kp 8000,
 * Ki 0, Kd 6000 N m per rad), as the bench's built-in flight computer does.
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

#define SESSION_MAGIC 0x4D503248u
#define STATE_MAGIC 0x4D503253u
#define STATE6_MAGIC 0x4D503236u
#define COMMAND_MAGIC 0x4D503243u
#define VERSION 2u
#define SESSION_SIZE (4 + 4 + 8 + 4 + 4 + 8 + 5 * 8)
#define STATE_SIZE (4 + 4 + 8 + 9 * 8)
#define STATE6_SIZE (4 + 4 + 8 + 24 * 8)
#define COMMAND_SIZE (4 + 4 + 8 + 4 * 8)

static const double KP = 12.5, KI = 0.08, KD = 5.2, TAU = 0.05;
static const double ROLL_KP = 8000.0, ROLL_KI = 0.0, ROLL_KD = 6000.0;

/* One axis' PID with its derivative filter (the first update only sets the filter). */
typedef struct { double kp, ki, kd, integral, filtered, e_prev; } axis_t;

static double axis_update(axis_t *a, double e, int first, double dt, double alpha) {
    if (first) a->filtered = e;
    else {
        a->integral = a->integral + dt * a->e_prev;
        a->filtered = a->filtered + alpha * (a->e_prev - a->filtered);
    }
    a->e_prev = e;
    return a->kp * e + a->ki * a->integral + a->kd * (e - a->filtered) / TAU;
}

static void put_command(unsigned char *p, uint32_t flags, uint64_t frame, double u, double u_yaw, double torque) {
    uint32_t magic = COMMAND_MAGIC;
    double thrust = NAN;
    memcpy(p, &magic, 4); memcpy(p + 4, &flags, 4); memcpy(p + 8, &frame, 8);
    memcpy(p + 16, &u, 8); memcpy(p + 24, &u_yaw, 8); memcpy(p + 32, &torque, 8); memcpy(p + 40, &thrust, 8);
}

/* One flight: hello (repeated every 200 ms until the session packet, for up to 60 s), then the
 * PID for every state packet until the bench's last packet. Returns 0 at the end of the flight,
 * 1 when the bench went quiet, 2 for a flight this client cannot fly. */
static int fly_one(int fd, const struct sockaddr_in *bench) {
    unsigned char out[COMMAND_SIZE], hello[COMMAND_SIZE], in[512];
    struct timeval hello_tv = {0, 200000}, tv = {60, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &hello_tv, sizeof hello_tv);
    put_command(hello, 2u, 0, 0.0, 0.0, 0.0); /* flags bit 1: hello */
    sendto(fd, hello, COMMAND_SIZE, 0, (const struct sockaddr *)bench, sizeof *bench);
    axis_t pitch = {KP, KI, KD, 0, 0, 0}, yaw = {KP, KI, KD, 0, 0, 0}, roll = {ROLL_KP, ROLL_KI, ROLL_KD, 0, 0, 0};
    double t_prev = 0.0, alpha = 0.0, dt_cached = -1.0;
    int first = 1, tries = 0, session = 0;
    for (;;) {
        ssize_t n = recv(fd, in, sizeof in, 0);
        if (n < 0 && first && !session && ++tries < 300) {
            sendto(fd, hello, COMMAND_SIZE, 0, (const struct sockaddr *)bench, sizeof *bench);
            continue;
        }
        if (n < 0) { fprintf(stderr, "pid_client: the bench went quiet\n"); return 1; }
        setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        if (n == SESSION_SIZE) {
            uint32_t magic, version, dof, throttle; uint64_t flight_id;
            memcpy(&magic, in, 4); memcpy(&version, in + 4, 4); memcpy(&flight_id, in + 8, 8);
            memcpy(&dof, in + 16, 4); memcpy(&throttle, in + 20, 4);
            if (magic != SESSION_MAGIC) continue;
            if (version != VERSION || throttle != 0) {
                fprintf(stderr, "pid_client: cannot fly flight %#llx: protocol version %u (this client speaks %u), "
                        "throttle %u (this client flies attitude only)\n", (unsigned long long)flight_id, version,
                        VERSION, throttle);
                return 2;
            }
            session = 1;
            continue;
        }
        if (n != STATE_SIZE && n != STATE6_SIZE) continue;
        int six = n == STATE6_SIZE;
        uint32_t magic, flags; uint64_t frame; double t, theta, ref, psi = 0, phi = 0, psi_ref = 0, phi_ref = 0;
        memcpy(&magic, in, 4); memcpy(&flags, in + 4, 4); memcpy(&frame, in + 8, 8);
        memcpy(&t, in + 16, 8); memcpy(&theta, in + 24, 8); memcpy(&ref, in + 40, 8);
        if (magic != (six ? STATE6_MAGIC : STATE_MAGIC)) continue;
        if (flags & 1u) return 0;
        if (six) { /* after the planar fields (9 doubles from offset 16): psi, phi, psi_ref, phi_ref */
            memcpy(&psi, in + 88, 8); memcpy(&phi, in + 96, 8); memcpy(&psi_ref, in + 104, 8); memcpy(&phi_ref, in + 112, 8);
        }
        double dt = first ? 0.0 : t - t_prev;
        if (!first && dt != dt_cached) { dt_cached = dt; alpha = -expm1(-dt / TAU); }
        t_prev = t;
        double u = axis_update(&pitch, ref - theta, first, dt, alpha);
        double u_yaw = six ? axis_update(&yaw, psi_ref - psi, first, dt, alpha) : 0.0;
        double torque = six ? axis_update(&roll, phi_ref - phi, first, dt, alpha) : 0.0;
        first = 0;
        put_command(out, 0u, frame, u, u_yaw, torque);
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
        /* serving: hello again for the next flight (a new session); the bench gone quiet is the end */
        if (!serve) return code;
        if (code == 1) return 0;
        if (code != 0) return code;
    }
}
