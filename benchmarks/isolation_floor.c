/* The floor of isolation's round trip: what the operating system takes for the handshake of
 * cosim/fmi/isolation/shared.c, with nothing else (benchmarks/isolation_floor.py builds and drives it).
 *
 * The master and its hosts are processes (fork) that share one block each (an anonymous shared
 * mapping); a round trip is shared.c's own: the master bumps `request` (wake_sleeper: a futex wake only
 * when the host sleeps), then waits until `reply` is the same number (sleep_on: the flag, then a futex
 * wait); the host, woken, answers at once the same way.  No values, no FMU, no clock, no look at the
 * process: the rest of a step through the proxy is ours (proxy_finish, host_serve, the step loop).
 * shared.c is included, not copied: the Head, its flags and the two functions are the ones the proxy uses.
 *
 * floor_measure(n, hosts, at_once, master_cpu, host_cpu, out): n round trips with each of `hosts`
 * hosts, one after the other (the compiled loop's order: request, reply, next FMU) or, at_once, every
 * host woken first and then every reply waited for (what a Jacobi step could do); the master on the
 * core master_cpu and the hosts on host_cpu (-1: where the scheduler puts them).  out[0]: wall time
 * per round trip [s], out[1]: CPU time of the master and the hosts per round trip [s], out[2]: futex
 * waits of the master per round trip, out[3]: the hosts'.  Returns 0, or -1 (fork, mmap, a host that died).
 */
#include "shared.c"

#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>

#define MAX_HOSTS 16
#define WARM_UP 2000

static void pin(int cpu) {
    cpu_set_t set;
    if (cpu < 0)
        return;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    sched_setaffinity(0, sizeof set, &set);
}

static double cpu_of(int who) {
    struct rusage u;
    getrusage(who, &u);
    return (double)(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * (double)(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

/* The host: answer every request as host_serve does one that needs no call; op 0 ends it.  Its waits
 * and CPU time are counted from the first request after the warm-up (written into `counts`). */
static void serve(Head *head, double *counts) {
    uint32_t seen = 0;
    long waits = 0;
    double c0 = 0;
    for (;;) {
        uint32_t r = __atomic_load_n(&head->request, __ATOMIC_ACQUIRE);
        if (r == seen) {
            ++waits;
            sleep_on(&head->request, r, &head->host_sleeps, 1.0);
            continue;
        }
        seen = r;
        if (r == WARM_UP + 1) {
            waits = 0;
            c0 = cpu_of(RUSAGE_SELF);
        }
        if (head->op == 0) {
            counts[0] = (double)waits;
            counts[1] = cpu_of(RUSAGE_SELF) - c0;
            _exit(0);
        }
        wake_sleeper(&head->reply, r, &head->master_sleeps);
    }
}

static void ask(Head *head, uint32_t seq) {
    wake_sleeper(&head->request, seq, &head->host_sleeps);
}

/* proxy_finish without its looks at the clock: -1 when the host is gone (seen after a wait that timed out) */
static int await(Head *head, uint32_t seq, pid_t pid, long *waits) {
    uint32_t r;
    int status;
    while ((r = __atomic_load_n(&head->reply, __ATOMIC_ACQUIRE)) != seq) {
        ++*waits;
        if (sleep_on(&head->reply, r, &head->master_sleeps, WAIT_SLICE) != 0 && errno == ETIMEDOUT
            && waitpid(pid, &status, WNOHANG) == pid)
            return -1;
    }
    return 0;
}

int floor_measure(long n, int hosts, int at_once, int master_cpu, int host_cpu, double *out) {
    size_t stride = (sizeof(Head) + 4095) / 4096 * 4096;
    char *blocks;
    double *counts;
    long master_waits = 0, waited_before = 0;
    pid_t pids[MAX_HOSTS];
    cpu_set_t before;
    double t0 = 0, c0 = 0;
    long k, total = n + WARM_UP;
    int i, status, lost = 0;
    if (hosts < 1 || hosts > MAX_HOSTS)
        return -1;
    blocks = mmap(NULL, stride * (size_t)hosts + 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (blocks == MAP_FAILED)
        return -1;
    counts = (double *)(blocks + stride * (size_t)hosts);      /* each host's waits and CPU time, written as it ends */
    sched_getaffinity(0, sizeof before, &before);
    pin(master_cpu);
    for (i = 0; i < hosts; i++) {
        ((Head *)(blocks + stride * (size_t)i))->op = OP_STEP;
        pids[i] = fork();
        if (pids[i] == 0) {
            pin(host_cpu);
            serve((Head *)(blocks + stride * (size_t)i), counts + 2 * i);
        }
        if (pids[i] < 0) {
            while (i--)
                kill(pids[i], SIGKILL), waitpid(pids[i], &status, 0);
            munmap(blocks, stride * (size_t)hosts + 4096);
            sched_setaffinity(0, sizeof before, &before);
            return -1;
        }
    }
    for (k = 1; k <= total && !lost; k++) {
        if (k == WARM_UP + 1) {
            t0 = now();
            c0 = cpu_of(RUSAGE_THREAD);
            waited_before = master_waits;
        }
        if (at_once) {
            for (i = 0; i < hosts; i++)
                ask((Head *)(blocks + stride * (size_t)i), (uint32_t)k);
            for (i = 0; i < hosts; i++)
                lost |= await((Head *)(blocks + stride * (size_t)i), (uint32_t)k, pids[i], &master_waits);
        } else
            for (i = 0; i < hosts; i++) {
                ask((Head *)(blocks + stride * (size_t)i), (uint32_t)k);
                lost |= await((Head *)(blocks + stride * (size_t)i), (uint32_t)k, pids[i], &master_waits);
            }
    }
    out[0] = (now() - t0) / (double)(n * hosts);
    out[1] = cpu_of(RUSAGE_THREAD) - c0;
    out[2] = (double)(master_waits - waited_before) / (double)(n * hosts);
    for (i = 0; i < hosts; i++) {
        Head *head = (Head *)(blocks + stride * (size_t)i);
        head->op = 0;
        ask(head, (uint32_t)total + 1);
    }
    out[3] = 0;
    for (i = 0; i < hosts; i++) {
        if (lost)
            kill(pids[i], SIGKILL);
        waitpid(pids[i], &status, 0);
        out[3] += counts[2 * i];
        out[1] += counts[2 * i + 1];
    }
    out[3] /= (double)(n * hosts);
    out[1] /= (double)(n * hosts);
    munmap(blocks, stride * (size_t)hosts + 4096);
    sched_setaffinity(0, sizeof before, &before);
    return lost ? -1 : 0;
}
