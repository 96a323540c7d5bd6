/*
 * wristctl-pil: processor-in-the-loop twin of the wristctl AVR image.
 *
 * Runs the real ELF (build/avr/wristctl.elf) in simavr as an ATmega2560 at 16 MHz, bridges
 * USART0 to a pty of its own (published as the first JSON line on stdout; never the fixed
 * /tmp/simavr-uart0 link, so runs can go in parallel), watches the STEP/DIR/ENABLE pins of
 * the four DM542s with exact cycle timestamps, and measures, cycle-exactly:
 *   - every STEP edge against the edge the firmware planned (trace marker, firmware/avr/trace.h),
 *   - STEP high/low times and DIR setup against the DM542's limits (violations counted),
 *   - cycles per control tick and per planning pass (trace markers, minus interrupt time),
 *   - how late after its tick interrupt each tick's work began and ended (the latest of each: an
 *     end at or after two periods is the firmware's tick overrun, so the largest end is the
 *     margin a run left), and tick interrupts lost (interrupts held off for over a period),
 *   - cycles per interrupt (simavr's "running" IRQ of each vector, entry to reti),
 *   - CPU load (cycles not asleep), RAM use at the deepest stack (the firmware paints the
 *     stack with 0xC5 at boot; read back at exit).
 * At exit (--ms elapsed, "quit" on stdin, SIGTERM/SIGINT) it prints a JSON summary line.
 *
 * stdout: JSON lines only ({"event":"ready",...} first, {"event":"summary",...} last).
 * stderr: simavr's own output and diagnostics. stdin: commands, one per line:
 *   pattern N [L]   select demo pattern N (0 = none) at speed level L (drives PK0..PK5)
 *   summary         print a summary line now
 *   quit            stop and print the final summary
 *
 * The plant (sim/plant.h, the C++ wrist of sim/, linked in): with --plant, every STEP rising
 * edge moves that motor's spool by one microstep at its cycle (spool = steps / steps_per_m, as
 * the native device), and the plant is integrated by RK4 in 0.1 ms substeps aligned to the MCU
 * clock, each with the spools as they stand at its midpoint. MCU time: the firmware's clock is
 * Timer2 ticks x 1000 us from the cycle the timers start (trace marker 0x07), so the state at
 * MCU time k ms is the plant at cycle start + 16,000 k.
 * Pose side channel (--pose-socket PATH), the virtual device's format (wristctl/vdev.py): a
 * Unix SOCK_SEQPACKET server; each packet is "WPOS" + u32 count + count records <I4d (MCU time
 * in us, theta_ulnar, theta_flexion, omega_ulnar, omega_flexion), one record per tick.
 * --pose-socket auto: pose.sock in a folder of its own, $TMPDIR/wristctl-pil-XXXXXX (ready
 * names it). The socket (and that folder) go at every exit the harness lives to see (the end,
 * quit, stdin closed: its parent gone, SIGTERM/SIGINT, a start that fails): a host that dies,
 * SIGKILL included, leaves nothing behind, since stdin closing stops the harness.
 * Function timing (--measure NAME=ADDR, byte address): cycles from the function's first
 * instruction to its return, minus the interrupts taken meanwhile (min/median/max).
 * Sleep: simavr 1.6 does not wake a sleeping core for an interrupt that became pending while
 * another handler ran (until some further interrupt is raised); the run loop wakes it.
 * --realtime paces the simulated clock to wall time (whether the firmware sleeps or not).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <gelf.h>
#include <libelf.h>
#include <pthread.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <math.h>
#include <time.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_timer.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"
#include "sim_irq.h"
#include <pty.h>
#include <termios.h>

#include "../plant.h"

#define MOTORS 4
#define F_CPU 16000000u

/* DM542 limits in cycles at 16 MHz. */
#define DM542_HIGH_MIN 40u  /* 2.5 us */
#define DM542_LOW_MIN 40u   /* 2.5 us */
#define DM542_SETUP_MIN 80u /* 5 us */

/* Must match firmware/avr/pins.h and trace.h. */
static const char kStepPort[MOTORS] = {'B', 'E', 'H', 'L'};
static const int kStepBit[MOTORS] = {5, 3, 3, 3};
static const char kTimerName[MOTORS] = {'1', '3', '4', '5'};
#define DIR_BIT(m) (2 * (m))
#define EN_BIT(m) (2 * (m) + 1)
#define GPIOR0_ADDR 0x3E /* data-space addresses */
#define GPIOR1_ADDR 0x4A
#define GPIOR2_ADDR 0x4B
enum { T_TICK_BEGIN = 1, T_TICK_END = 2, T_PLAN_BEGIN = 3, T_PLAN_END = 4, T_BOOT = 5, T_OVERRUN = 6,
       T_TIMERS_STARTED = 7, T_TICK_LATE = 8 };
#define TICK_CYCLES 16000u
#define SUBSTEP_CYCLES 1600u
#define T_PLANNED 0x10
#define T_LATE 0x20
#define T_LATE_FALL 0x30
/* Interrupt vectors (avr-libc iomxx0_1.h). */
enum { V_TIMER2_COMPA = 13, V_TIMER1_COMPA = 17, V_USART0_RX = 25, V_USART0_UDRE = 26, V_TIMER3_COMPA = 32,
       V_TIMER4_COMPA = 42, V_TIMER5_COMPA = 47 };
static const int kStepVector[MOTORS] = {V_TIMER1_COMPA, V_TIMER3_COMPA, V_TIMER4_COMPA, V_TIMER5_COMPA};

/* ---- statistics ---- */
typedef struct {
  uint64_t n;
  uint64_t sum;
  uint64_t min, max;
  uint32_t *v; /* samples, for the median (only where asked) */
  size_t cap;
} stat_t;

static void stat_add(stat_t *s, uint64_t x, int keep) {
  if (!s->n || x < s->min) s->min = x;
  if (!s->n || x > s->max) s->max = x;
  s->n++;
  s->sum += x;
  if (keep) {
    if (s->n > s->cap) {
      s->cap = s->cap ? s->cap * 2 : 4096;
      s->v = realloc(s->v, s->cap * sizeof *s->v);
    }
    s->v[s->n - 1] = (uint32_t)x;
  }
}
static int cmp_u32(const void *a, const void *b) {
  uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
  return x < y ? -1 : x > y;
}
static uint64_t stat_median(stat_t *s) {
  if (!s->n || !s->v) return 0;
  uint32_t *c = malloc(s->n * sizeof *c);
  memcpy(c, s->v, s->n * sizeof *c);
  qsort(c, s->n, sizeof *c, cmp_u32);
  uint64_t m = c[s->n / 2];
  free(c);
  return m;
}

/* ---- state ---- */
static avr_t *avr;
static FILE *out;      /* JSON lines (the original stdout) */
static FILE *g_logf;     /* optional cycle-exact event log */
static volatile sig_atomic_t g_stop;
static avr_timer_t *g_timer[MOTORS];
static avr_uart_t *g_uart0;

typedef struct {
  int step, dir, en;   /* pin levels */
  uint64_t rise, fall, dir_change;
  int have_rise, have_fall, have_dir;
  uint64_t steps;
  int64_t position;
  uint16_t planned[64]; /* FIFO of planned rising-edge counts */
  unsigned ph, pt;
  uint64_t unplanned, late_marks, late_falls, steps_disabled;
  uint64_t v_high, v_low, v_setup, v_dir_during_pulse;
  uint64_t high_min, low_min, setup_min;
  int64_t err_min, err_max;
  uint64_t err_n, err_abs_max, err_nonzero;
} motor_t;
static motor_t M[MOTORS];

typedef struct {
  int running;
  uint64_t start;
  uint64_t entries;  /* counted on entry: a run cut off inside an interrupt still counts it */
  stat_t st;
} vec_t;
static vec_t V[64];
static int g_isr_depth;
static uint64_t g_isr_cycles; /* total cycles spent in interrupts */

static uint64_t g_tick_begin, g_tick_isr0, g_plan_begin, g_plan_isr0;
static int g_in_tick, g_in_plan;
static stat_t g_tick, g_tick_wall, g_plan;
static uint64_t g_ticks_late; /* ticks that ended in the next period (in time) */
/* Tick work against its own period, from the tick interrupt that began it (the firmware's tick
   count is the number of tick interrupts taken, as its overrun check counts): the latest begin
   and end seen. An end at or after board::kPlanAhead periods (32,000 cycles) is an overrun:
   tick_end_max_cycles is the margin the heaviest moment of a run left. A tick interrupt lost
   (interrupts held off for more than a period) is counted apart. */
static uint64_t g_tick_isr_at[64]; /* entry cycle of tick interrupt k at [k & 63] */
static uint64_t g_tick_period0, g_tick_begin_max, g_tick_end_max;
static int g_tick_period_known;
static uint64_t g_ticks, g_overruns, g_overrun_ticks, g_boot_mcusr = 0xFFFF, g_boots;
static uint64_t g_idle_cycles;
static uint64_t g_uart_in, g_uart_out;
static int g_realtime;

/* ---- plant and pose side channel ---- */
static int g_have_plant;
static wr_plant g_plant;
static double g_steps_per_m = 1.0;
static double g_x[4];
static int64_t g_spool_steps[MOTORS]; /* steps emitted (position) as the plant sees them */
static int g_clock_started;
static uint64_t g_clock0;     /* cycle of MCU time 0 */
static uint64_t g_plant_t;    /* cycle up to which the plant is integrated */
static uint64_t g_plant_substeps;
static int g_pose_srv = -1;
static const char *g_pose_path;
static char g_pose_dir[4096]; /* the folder of --pose-socket auto ("" otherwise) */
static char g_pose_auto[sizeof g_pose_dir + 16];

/* (atexit, and before the final _exit) */
static void pose_remove(void) {
  if (g_pose_path) unlink(g_pose_path);
  if (g_pose_dir[0]) rmdir(g_pose_dir);
}
static int g_pose_cli[8];
static int g_pose_ncli;
static uint64_t g_pose_dropped, g_pose_sent;
#define POSE_MAX 100
static uint8_t g_pose_buf[8 + POSE_MAX * 36];
static int g_pose_n;
static double g_pose_flush_wall;
static int g_diverged;

static double wall_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void pose_flush(void) {
  if (!g_pose_n) return;
  memcpy(g_pose_buf, "WPOS", 4);
  const uint32_t n = (uint32_t)g_pose_n;
  memcpy(g_pose_buf + 4, &n, 4);
  const size_t len = 8 + (size_t)g_pose_n * 36;
  for (int i = 0; i < g_pose_ncli;) {
    ssize_t r = send(g_pose_cli[i], g_pose_buf, len, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      g_pose_dropped++;
    } else if (r < 0) {
      close(g_pose_cli[i]);
      g_pose_cli[i] = g_pose_cli[--g_pose_ncli];
      continue;
    } else {
      g_pose_sent++;
    }
    ++i;
  }
  g_pose_n = 0;
  g_pose_flush_wall = wall_now();
}

static void pose_accept(void) {
  if (g_pose_srv < 0) return;
  for (;;) {
    int c = accept(g_pose_srv, NULL, NULL);
    if (c < 0) return;
    if (g_pose_ncli >= 8) {
      close(c);
      continue;
    }
    g_pose_cli[g_pose_ncli++] = c;
  }
}

static void pose_record(uint32_t t_us) {
  if (!g_pose_ncli) return;
  uint8_t *r = g_pose_buf + 8 + (size_t)g_pose_n * 36;
  memcpy(r, &t_us, 4);
  memcpy(r + 4, g_x, 32);
  if (++g_pose_n >= POSE_MAX) pose_flush();
}

/* Integrate every substep whose midpoint lies before `upto` (the edges up to it are known). */
static void plant_advance(uint64_t upto) {
  if (!g_have_plant || !g_clock_started) return;
  const double dt = (double)SUBSTEP_CYCLES / F_CPU;
  while (g_plant_t + SUBSTEP_CYCLES / 2 <= upto) {
    double sp[MOTORS];
    for (int m = 0; m < MOTORS; ++m) sp[m] = (double)g_spool_steps[m] / g_steps_per_m;
    wr_plant_rk4(&g_plant, g_x, sp, dt, 1);
    g_plant_t += SUBSTEP_CYCLES;
    g_plant_substeps++;
    if (!(isfinite(g_x[0]) && isfinite(g_x[1]) && isfinite(g_x[2]) && isfinite(g_x[3]))) {
      if (!g_diverged) fprintf(stderr, "wristctl-pil: the plant diverged at cycle %llu\n", (unsigned long long)g_plant_t);
      g_diverged = 1;
      memset(g_x, 0, sizeof g_x);
    }
    if ((g_plant_t - g_clock0) % TICK_CYCLES == 0) pose_record((uint32_t)(((g_plant_t - g_clock0) / TICK_CYCLES) * 1000u));
  }
}

static void plant_step(int m, int dir, uint64_t cycle) {
  plant_advance(cycle);
  g_spool_steps[m] += dir;
}

/* ---- function timing by program counter ---- */
#define MEASURE_MAX 16
typedef struct {
  char name[48];
  uint32_t pc;      /* byte address of the first instruction */
  int active;
  uint32_t ret_pc;  /* where it returns to */
  uint16_t ret_sp;  /* SP after the return */
  uint64_t start, isr0;
  stat_t st;
} measure_t;
static measure_t g_meas[MEASURE_MAX];
static int g_nmeas;

/* Demo selection requested from stdin, applied in the simulation thread. */
static volatile int g_req_pattern = -1, g_req_level;
static volatile int g_req_summary;

static void logev(const char *ev, int motor, long long value) {
  if (g_logf) fprintf(g_logf, "%llu,%s,%d,%lld\n", (unsigned long long)avr->cycle, ev, motor, value);
}

/* ---- pins ---- */
static void on_step(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  const int m = (int)(intptr_t)param;
  motor_t *mo = &M[m];
  const int level = (value & 0xFF) ? 1 : 0;
  if (level == mo->step) return;
  mo->step = level;
  const uint64_t now = avr->cycle;
  if (level) {
    mo->steps++;
    mo->position += mo->dir ? 1 : -1;
    if (mo->en) mo->steps_disabled++; /* ENABLE high = driver off */
    if (mo->have_fall) {
      const uint64_t low = now - mo->fall;
      if (low < mo->low_min) mo->low_min = low;
      if (low < DM542_LOW_MIN) mo->v_low++;
    }
    if (mo->have_dir) {
      const uint64_t setup = now - mo->dir_change;
      if (setup < mo->setup_min) mo->setup_min = setup;
      if (setup < DM542_SETUP_MIN) mo->v_setup++;
      mo->have_dir = 0; /* setup is measured once per direction change */
    }
    if (mo->ph != mo->pt) {
      const uint16_t p = mo->planned[mo->pt++ & 63];
      /* The compare for count P fires when the timer reads P + 1 (simavr, clk/1). */
      const int16_t err = (int16_t)(uint16_t)((now - g_timer[m]->tov_base) - p - 1u);
      if (err < mo->err_min) mo->err_min = err;
      if (err > mo->err_max) mo->err_max = err;
      const uint64_t ae = (uint64_t)(err < 0 ? -err : err);
      if (ae > mo->err_abs_max) mo->err_abs_max = ae;
      if (err) mo->err_nonzero++;
      mo->err_n++;
      logev("rise", m, err);
    } else {
      mo->unplanned++;
      logev("rise", m, 99999);
    }
    mo->rise = now;
    mo->have_rise = 1;
    plant_step(m, mo->dir ? 1 : -1, now);
  } else {
    if (mo->have_rise) {
      const uint64_t high = now - mo->rise;
      if (high < mo->high_min) mo->high_min = high;
      if (high < DM542_HIGH_MIN) mo->v_high++;
    }
    mo->fall = now;
    mo->have_fall = 1;
    logev("fall", m, 0);
  }
}

static void on_porta(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  const int bit = (int)(intptr_t)param;
  const int m = bit / 2;
  const int level = (value & 0xFF) ? 1 : 0;
  motor_t *mo = &M[m];
  if (bit & 1) {
    if (level != mo->en) logev("enable", m, !level);
    mo->en = level;
  } else if (level != mo->dir) {
    mo->dir = level;
    mo->dir_change = avr->cycle;
    mo->have_dir = 1;
    if (mo->step) mo->v_dir_during_pulse++;
    logev("dir", m, level);
  }
}

/* ---- interrupts ---- */
static void on_vector(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  vec_t *v = &V[(intptr_t)param];
  if (value) {
    if (!v->running) {
      v->running = 1;
      v->start = avr->cycle;
      v->entries++;
      g_isr_depth++;
      if ((intptr_t)param == V_TIMER2_COMPA) g_tick_isr_at[v->entries & 63] = avr->cycle;
    }
  } else if (v->running) {
    v->running = 0;
    g_isr_depth--;
    const uint64_t d = avr->cycle - v->start;
    g_isr_cycles += d;
    stat_add(&v->st, d, 0);
  }
}

/* ---- trace markers ---- */
static void on_marker(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq, (void)param;
  const uint8_t code = (uint8_t)value;
  const uint16_t val = (uint16_t)(avr->data[GPIOR1_ADDR] | (avr->data[GPIOR2_ADDR] << 8));
  const uint64_t now = avr->cycle;
  if (g_logf) fprintf(g_logf, "%llu,mark,%d,%u\n", (unsigned long long)now, code, val);
  if ((code & 0xF0) == T_PLANNED && (code & 0x0F) < MOTORS) {
    motor_t *mo = &M[code & 0x0F];
    if (mo->ph - mo->pt < 64) mo->planned[mo->ph++ & 63] = val;
    return;
  }
  if ((code & 0xF0) == T_LATE_FALL && (code & 0x0F) < MOTORS) {
    M[code & 0x0F].late_falls++;
    return;
  }
  if ((code & 0xF0) == T_LATE && (code & 0x0F) < MOTORS) {
    M[code & 0x0F].late_marks++;
    logev("late", code & 0x0F, val);
    return;
  }
  switch (code) {
    case T_TICK_BEGIN:
      g_tick_period_known = 0;
      {
        /* the marker carries the tick count (16 bits): the interrupt that made it */
        const uint64_t k = V[V_TIMER2_COMPA].entries;
        const uint16_t back = (uint16_t)((uint16_t)k - val);
        if (back < 64 && back < k) {
          g_tick_period0 = g_tick_isr_at[(k - back) & 63];
          g_tick_period_known = 1;
          if (now - g_tick_period0 > g_tick_begin_max) g_tick_begin_max = now - g_tick_period0;
        }
      }
      g_tick_begin = now;
      g_tick_isr0 = g_isr_cycles;
      g_in_tick = 1;
      break;
    case T_TICK_END:
      if (g_in_tick) {
        const uint64_t wall = now - g_tick_begin;
        stat_add(&g_tick_wall, wall, 0);
        stat_add(&g_tick, wall - (g_isr_cycles - g_tick_isr0), 1);
        g_ticks++;
        if (g_tick_period_known && now - g_tick_period0 > g_tick_end_max) g_tick_end_max = now - g_tick_period0;
      }
      g_in_tick = 0;
      break;
    case T_PLAN_BEGIN:
      g_plan_begin = now;
      g_plan_isr0 = g_isr_cycles;
      g_in_plan = 1;
      break;
    case T_PLAN_END:
      if (g_in_plan) stat_add(&g_plan, now - g_plan_begin - (g_isr_cycles - g_plan_isr0), 1);
      g_in_plan = 0;
      break;
    case T_BOOT:
      g_boot_mcusr = val;
      g_boots++;
      break;
    case T_TIMERS_STARTED:
      if (!g_clock_started) {
        g_clock_started = 1;
        g_clock0 = now;
        g_plant_t = now;
        pose_record(0);
      }
      break;
    case T_OVERRUN:
      g_overruns++;
      g_overrun_ticks += val;
      break;
    case T_TICK_LATE:
      g_ticks_late++;
      break;
    default:
      break;
  }
}

static int g_pty_master = -1;
static uint8_t g_pty_rx[8192], g_pty_tx[65536];
static size_t g_pty_rx_r, g_pty_rx_n, g_pty_tx_n;
static uint64_t g_pty_tx_dropped;

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq, (void)param;
  g_uart_out++;
  if (g_pty_tx_n < sizeof g_pty_tx) g_pty_tx[g_pty_tx_n++] = (uint8_t)value;
  else g_pty_tx_dropped++;
}

/* Moves bytes between the pty and USART0 (this thread only): host bytes enter the UART's input
   FIFO while it has room (the UART then delivers them at the baud rate), output goes out. */
static void pty_service(void) {
  if (g_pty_master < 0) return;
  if (g_pty_rx_r == g_pty_rx_n) {
    ssize_t r = read(g_pty_master, g_pty_rx, sizeof g_pty_rx);
    g_pty_rx_r = 0;
    g_pty_rx_n = r > 0 ? (size_t)r : 0;
  }
  avr_irq_t *in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  while (g_pty_rx_r < g_pty_rx_n && avr_regbit_get(avr, g_uart0->rxen) &&
         (uint16_t)(g_uart0->input.write - g_uart0->input.read) % 64u < 48u) {
    avr_raise_irq(in, g_pty_rx[g_pty_rx_r++]);
  }
  if (g_pty_tx_n) {
    ssize_t w = write(g_pty_master, g_pty_tx, g_pty_tx_n);
    if (w > 0) {
      memmove(g_pty_tx, g_pty_tx + w, g_pty_tx_n - (size_t)w);
      g_pty_tx_n -= (size_t)w;
    } else if (w < 0 && errno == EIO) {
      g_pty_tx_n = 0; /* nobody has the pty open */
    }
  }
}
static void on_uart_in(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq, (void)value, (void)param;
  g_uart_in++;
}

/* ---- sleep: count idle cycles (pacing to wall time is the run loop's, see --realtime) ---- */
static uint64_t g_wakeups_fixed;
static void on_sleep(struct avr_t *a, avr_cycle_count_t how_long) {
  (void)a;
  g_idle_cycles += how_long + 1; /* the core adds 1 + how_long cycles */
}

static void logger(avr_t *a, const int level, const char *format, va_list ap) {
  (void)a;
  if (level <= LOG_ERROR) vfprintf(stderr, format, ap);
}

/* ---- demo pins (PK0..PK5, active low; the harness plays the pull-ups) ---- */
static int g_no_overrun_fault;
static void drive_demo(int pattern, int level) {
  const int sel = (pattern & 7) | ((level & 7) << 3) | (g_no_overrun_fault ? 0x40 : 0);
  /* An external pull on the pins, so the firmware's PORTK pull-ups do not override it. */
  avr_ioport_external_t ext = {.name = 'K', .mask = 0xFF, .value = (uint8_t)~sel & 0xFF};
  avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('K'), &ext);
  for (int b = 0; b < 8; ++b)
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), b), (sel >> b) & 1 ? 0 : 1);
}

/* ---- symbols ---- */
static int elf_symbol(const char *path, const char *name, uint32_t *value) {
  int found = 0;
  if (elf_version(EV_CURRENT) == EV_NONE) return 0;
  int fd = open(path, O_RDONLY);
  if (fd < 0) return 0;
  Elf *e = elf_begin(fd, ELF_C_READ, NULL);
  Elf_Scn *scn = NULL;
  while (e && !found && (scn = elf_nextscn(e, scn))) {
    GElf_Shdr sh;
    if (!gelf_getshdr(scn, &sh) || sh.sh_type != SHT_SYMTAB) continue;
    Elf_Data *d = elf_getdata(scn, NULL);
    const size_t n = sh.sh_size / (sh.sh_entsize ? sh.sh_entsize : 1);
    for (size_t i = 0; d && i < n; ++i) {
      GElf_Sym s;
      if (!gelf_getsym(d, (int)i, &s)) continue;
      const char *nm = elf_strptr(e, sh.sh_link, s.st_name);
      if (nm && !strcmp(nm, name)) {
        *value = (uint32_t)s.st_value;
        found = 1;
        break;
      }
    }
  }
  if (e) elf_end(e);
  close(fd);
  return found;
}

/* ---- summary ---- */
static uint32_t g_ram_end_of_data; /* _end, data-space address */

static void summary(FILE *f, const char *event) {
  uint64_t steps_total = 0, err_abs_max = 0, err_n = 0, err_nonzero = 0, late = 0, unplanned = 0, late_falls = 0;
  uint64_t hi_min = UINT64_MAX, lo_min = UINT64_MAX, su_min = UINT64_MAX;
  uint64_t v_high = 0, v_low = 0, v_setup = 0, v_dir = 0, steps_disabled = 0;
  for (int m = 0; m < MOTORS; ++m) {
    motor_t *mo = &M[m];
    steps_total += mo->steps;
    if (mo->err_abs_max > err_abs_max) err_abs_max = mo->err_abs_max;
    err_n += mo->err_n;
    err_nonzero += mo->err_nonzero;
    late += mo->late_marks;
    late_falls += mo->late_falls;
    unplanned += mo->unplanned;
    if (mo->high_min < hi_min) hi_min = mo->high_min;
    if (mo->low_min < lo_min) lo_min = mo->low_min;
    if (mo->setup_min < su_min) su_min = mo->setup_min;
    v_high += mo->v_high, v_low += mo->v_low, v_setup += mo->v_setup, v_dir += mo->v_dir_during_pulse;
    steps_disabled += mo->steps_disabled;
  }
  uint64_t step_isr_max = 0, step_isr_min = UINT64_MAX, step_isr_n = 0, step_isr_sum = 0, step_isr_entries = 0;
  for (int m = 0; m < MOTORS; ++m) {
    step_isr_entries += V[kStepVector[m]].entries;
    stat_t *s = &V[kStepVector[m]].st;
    if (!s->n) continue;
    if (s->max > step_isr_max) step_isr_max = s->max;
    if (s->min < step_isr_min) step_isr_min = s->min;
    step_isr_n += s->n;
    step_isr_sum += s->sum;
  }
  /* RAM: the firmware painted [_end, RAMEND] with 0xC5; the first byte that is not 0xC5 is
     the deepest the stack went. */
  uint32_t deepest = 0x21FF + 1;
  if (g_ram_end_of_data) {
    for (uint32_t a = g_ram_end_of_data; a <= 0x21FF; ++a)
      if (avr->data[a] != 0xC5) {
        deepest = a;
        break;
      }
  }
  const uint32_t static_ram = g_ram_end_of_data ? g_ram_end_of_data - 0x200 : 0;
  const uint32_t stack_max = 0x21FF + 1 - deepest;
  const double cycles = (double)avr->cycle;
#define U(x) ((unsigned long long)(x))
#define MINV(x) ((x) == UINT64_MAX ? -1LL : (long long)(x))
  fprintf(f, "{\"event\":\"%s\",\"cycles\":%llu,\"sim_ms\":%.3f,\"f_cpu\":%u,", event, U(avr->cycle),
          cycles * 1000.0 / F_CPU, F_CPU);
  fprintf(f, "\"control_tick_cycles_min\":%llu,\"control_tick_cycles_median\":%llu,\"control_tick_cycles_max\":%llu,"
          "\"control_tick_wall_cycles_max\":%llu,\"control_ticks\":%llu,\"tick_overruns\":%llu,\"ticks_late\":%llu,",
          U(g_tick.n ? g_tick.min : 0), U(stat_median(&g_tick)), U(g_tick.max), U(g_tick_wall.max), U(g_ticks),
          U(g_overrun_ticks), U(g_ticks_late));
  /* periods begun (less a margin for the interrupt's latency) against tick interrupts taken */
  const uint64_t periods = g_clock_started && avr->cycle > g_clock0 + 1000 ? (avr->cycle - g_clock0 - 1000) / TICK_CYCLES : 0;
  const uint64_t taken = V[V_TIMER2_COMPA].entries;
  fprintf(f, "\"tick_begin_max_cycles\":%llu,\"tick_end_max_cycles\":%llu,\"tick_interrupts_lost\":%llu,", U(g_tick_begin_max),
          U(g_tick_end_max), U(periods > taken ? periods - taken : 0));
  fprintf(f, "\"stepper_plan_cycles_min\":%llu,\"stepper_plan_cycles_median\":%llu,\"stepper_plan_cycles_max\":%llu,",
          U(g_plan.n ? g_plan.min : 0), U(stat_median(&g_plan)), U(g_plan.max));
  fprintf(f, "\"step_isr_cycles_min\":%lld,\"step_isr_cycles_mean\":%.1f,\"step_isr_cycles_max\":%llu,\"step_isrs\":%llu,",
          MINV(step_isr_min), step_isr_n ? (double)step_isr_sum / (double)step_isr_n : 0.0, U(step_isr_max),
          U(step_isr_entries));
  fprintf(f, "\"tick_isr_cycles_max\":%llu,\"uart_rx_isr_cycles_max\":%llu,\"uart_udre_isr_cycles_max\":%llu,",
          U(V[V_TIMER2_COMPA].st.max), U(V[V_USART0_RX].st.max), U(V[V_USART0_UDRE].st.max));
  fprintf(f, "\"tick_isr_cycles_total\":%llu,\"uart_rx_isr_cycles_total\":%llu,\"uart_udre_isr_cycles_total\":%llu,",
          U(V[V_TIMER2_COMPA].st.sum), U(V[V_USART0_RX].st.sum), U(V[V_USART0_UDRE].st.sum));
  fprintf(f, "\"step_error_cycles_max\":%llu,\"step_edges_measured\":%llu,\"step_edges_off_plan\":%llu,"
          "\"step_edges_late\":%llu,\"step_falls_late\":%llu,\"step_edges_unplanned\":%llu,",
          U(err_abs_max), U(err_n), U(err_nonzero), U(late), U(late_falls), U(unplanned));
  fprintf(f, "\"step_high_min_cycles\":%lld,\"step_low_min_cycles\":%lld,\"dir_setup_min_cycles\":%lld,",
          MINV(hi_min), MINV(lo_min), MINV(su_min));
  fprintf(f, "\"dm542_violations\":%llu,\"dm542\":{\"step_high\":%llu,\"step_low\":%llu,\"dir_setup\":%llu,"
          "\"dir_during_pulse\":%llu,\"steps_while_disabled\":%llu},",
          U(v_high + v_low + v_setup + v_dir), U(v_high), U(v_low), U(v_setup), U(v_dir), U(steps_disabled));
  fprintf(f, "\"steps_total\":%llu,\"step_rate_mean\":%.1f,\"steps\":[", U(steps_total),
          cycles > 0 ? (double)steps_total * F_CPU / cycles : 0.0);
  for (int m = 0; m < MOTORS; ++m) fprintf(f, "%s%llu", m ? "," : "", U(M[m].steps));
  fprintf(f, "],\"position\":[");
  for (int m = 0; m < MOTORS; ++m) fprintf(f, "%s%lld", m ? "," : "", (long long)M[m].position);
  fprintf(f, "],\"cpu_load\":%.4f,\"isr_load\":%.4f,", cycles > 0 ? 1.0 - (double)g_idle_cycles / cycles : 0.0,
          cycles > 0 ? (double)g_isr_cycles / cycles : 0.0);
  fprintf(f, "\"ram_static_bytes\":%u,\"stack_max_bytes\":%u,\"ram_bytes_max\":%u,\"ram_free_min_bytes\":%u,",
          static_ram, stack_max, static_ram + stack_max, deepest - (g_ram_end_of_data ? g_ram_end_of_data : deepest));
  fprintf(f, "\"functions\":{");
  for (int i = 0; i < g_nmeas; ++i) {
    measure_t *me = &g_meas[i];
    fprintf(f, "%s\"%s\":{\"calls\":%llu,\"min\":%llu,\"median\":%llu,\"max\":%llu,\"total\":%llu}", i ? "," : "",
            me->name, U(me->st.n), U(me->st.n ? me->st.min : 0), U(stat_median(&me->st)), U(me->st.max), U(me->st.sum));
  }
  fprintf(f, "},\"plant\":%s,\"pose\":[%.9g,%.9g,%.9g,%.9g],\"plant_substeps\":%llu,\"plant_diverged\":%d,"
          "\"pose_packets\":%llu,\"pose_dropped\":%llu,\"wakeups_fixed\":%llu,\"mcu_time_us\":%llu,",
          g_have_plant ? "true" : "false", g_x[0], g_x[1], g_x[2], g_x[3], U(g_plant_substeps), g_diverged,
          U(g_pose_sent), U(g_pose_dropped), U(g_wakeups_fixed),
          U(g_clock_started ? (avr->cycle - g_clock0) / 16u : 0));
  fprintf(f, "\"uart_bytes_to_mcu\":%llu,\"uart_bytes_from_mcu\":%llu,\"boots\":%llu,\"reset_cause\":%lld}\n",
          U(g_uart_in), U(g_uart_out), U(g_boots), g_boot_mcusr == 0xFFFF ? -1LL : (long long)g_boot_mcusr);
  fflush(f);
#undef U
#undef MINV
}

/* ---- stdin commands ---- */
static void *stdin_thread(void *arg) {
  (void)arg;
  char line[256];
  while (fgets(line, sizeof line, stdin)) {
    int p, l = 0;
    if (!strncmp(line, "quit", 4)) break;
    if (!strncmp(line, "summary", 7)) g_req_summary = 1;
    if (sscanf(line, "pattern %d %d", &p, &l) >= 1) {
      g_req_level = l;
      g_req_pattern = p;
    }
  }
  g_stop = 1; /* stdin closed or quit: the parent is gone or done */
  return NULL;
}

static void on_signal(int sig) {
  (void)sig;
  g_stop = 1;
}

static void usage(void) {
  fprintf(stderr,
          "usage: wristctl-pil [--ms N] [--realtime] [--pattern N] [--level L] [--summary FILE]\n"
          "                    [--log FILE] [--no-stdin] [--plant P,...] [--steps-per-m X]\n"
          "                    [--pose-socket PATH] [--measure NAME=ADDR]... [--bench-no-overrun-fault]\n"
          "                    firmware.elf\n"
          "  --plant: m,c,k,fc,ws,r,L,n,kt,pre,payload,gx,gy,gz,cos1,cos2,cos4,cos5,sin1,sin2,sin4,sin5\n");
  exit(2);
}

int main(int argc, char **argv) {
  const char *elf = NULL, *summary_path = NULL, *log_path = NULL, *plant_arg = NULL, *pose_path = NULL;
  double ms = 0;
  int pattern = 0, level = 0, use_stdin = 1;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--ms") && i + 1 < argc) ms = atof(argv[++i]);
    else if (!strcmp(argv[i], "--realtime")) g_realtime = 1;
    else if (!strcmp(argv[i], "--pattern") && i + 1 < argc) pattern = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--level") && i + 1 < argc) level = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--summary") && i + 1 < argc) summary_path = argv[++i];
    else if (!strcmp(argv[i], "--log") && i + 1 < argc) log_path = argv[++i];
    else if (!strcmp(argv[i], "--no-stdin")) use_stdin = 0;
    else if (!strcmp(argv[i], "--bench-no-overrun-fault")) g_no_overrun_fault = 1;
    else if (!strcmp(argv[i], "--plant") && i + 1 < argc) plant_arg = argv[++i];
    else if (!strcmp(argv[i], "--steps-per-m") && i + 1 < argc) g_steps_per_m = atof(argv[++i]);
    else if (!strcmp(argv[i], "--pose-socket") && i + 1 < argc) pose_path = argv[++i];
    else if (!strcmp(argv[i], "--measure") && i + 1 < argc) {
      const char *a = argv[++i], *eq = strchr(a, '=');
      if (!eq || g_nmeas >= MEASURE_MAX || (size_t)(eq - a) >= sizeof g_meas[0].name) usage();
      measure_t *me = &g_meas[g_nmeas++];
      memcpy(me->name, a, (size_t)(eq - a));
      me->pc = (uint32_t)strtoul(eq + 1, NULL, 0);
    }
    else if (argv[i][0] == '-') usage();
    else elf = argv[i];
  }
  if (!elf) usage();
  /* from here on a stop request only sets g_stop (the run loop then ends at once), so that the
     pose socket is removed whenever it is asked to stop */
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  signal(SIGPIPE, SIG_IGN);
  if (plant_arg) {
    double v[22];
    int n = 0;
    const char *c = plant_arg;
    while (n < 22 && *c) {
      char *e;
      v[n++] = strtod(c, &e);
      if (e == c) usage();
      c = *e == ',' ? e + 1 : e;
    }
    if (n != 22 || g_steps_per_m <= 0) usage();
    g_plant.m = v[0], g_plant.c = v[1], g_plant.k = v[2], g_plant.fc = v[3], g_plant.ws = v[4];
    g_plant.r = v[5], g_plant.L = v[6], g_plant.n = (int)v[7], g_plant.kt = v[8], g_plant.pre = v[9];
    g_plant.payload = v[10];
    for (int j = 0; j < 3; ++j) g_plant.grav[j] = v[11 + j];
    for (int j = 0; j < 4; ++j) g_plant.cos_a[j] = v[14 + j], g_plant.sin_a[j] = v[18 + j];
    g_have_plant = 1;
  }
  if (pose_path && !strcmp(pose_path, "auto")) {
    const char *tmp = getenv("TMPDIR");
    snprintf(g_pose_dir, sizeof g_pose_dir, "%s/wristctl-pil-XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(g_pose_dir)) {
      fprintf(stderr, "cannot make a folder for the pose socket (%s): %s\n", g_pose_dir, strerror(errno));
      return 1;
    }
    snprintf(g_pose_auto, sizeof g_pose_auto, "%s/pose.sock", g_pose_dir);
    pose_path = g_pose_auto;
  }
  if (pose_path) {
    g_pose_path = pose_path;
    atexit(pose_remove);
    struct sockaddr_un sa;
    memset(&sa, 0, sizeof sa);
    sa.sun_family = AF_UNIX;
    if (strlen(pose_path) >= sizeof sa.sun_path) {
      fprintf(stderr, "the pose socket's path is too long (%zu bytes, at most %zu): %s\n", strlen(pose_path),
              sizeof sa.sun_path - 1, pose_path);
      return 1;
    }
    strcpy(sa.sun_path, pose_path);
    unlink(pose_path);
    g_pose_srv = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK, 0);
    if (g_pose_srv < 0 || bind(g_pose_srv, (struct sockaddr *)&sa, sizeof sa) || listen(g_pose_srv, 8)) {
      fprintf(stderr, "cannot serve %s: %s\n", pose_path, strerror(errno));
      return 1;
    }
  }

  /* stdout carries JSON only: keep it, and send everything else written to fd 1 to stderr. */
  out = fdopen(dup(1), "w");
  dup2(2, 1);
  setvbuf(stdout, NULL, _IONBF, 0);
  avr_global_logger_set(logger);
  if (log_path && !(g_logf = fopen(log_path, "w"))) {
    fprintf(stderr, "cannot write %s: %s\n", log_path, strerror(errno));
    return 1;
  }
  if (g_logf) fprintf(g_logf, "cycle,event,motor,value\n");

  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf, &fw) != 0) {
    fprintf(stderr, "cannot read %s\n", elf);
    return 1;
  }
  strcpy(fw.mmcu, "atmega2560");
  fw.frequency = F_CPU;
  avr = avr_make_mcu_by_name(fw.mmcu);
  if (!avr) {
    fprintf(stderr, "simavr has no atmega2560\n");
    return 1;
  }
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  avr->frequency = F_CPU;
  avr->sleep = on_sleep;

  uint32_t end_sym;
  if (elf_symbol(elf, "_end", &end_sym)) g_ram_end_of_data = end_sym & 0xFFFF; /* 0x800000 + addr */

  for (avr_io_t *p = avr->io_port; p; p = p->next) {
    if (!strcmp(p->kind, "uart") && ((avr_uart_t *)p)->name == '0') g_uart0 = (avr_uart_t *)p;
    if (strcmp(p->kind, "timer")) continue;
    avr_timer_t *t = (avr_timer_t *)p;
    for (int m = 0; m < MOTORS; ++m)
      if (t->name == kTimerName[m]) g_timer[m] = t;
  }
  for (int m = 0; m < MOTORS; ++m) {
    if (!g_timer[m]) {
      fprintf(stderr, "timer %c not found\n", kTimerName[m]);
      return 1;
    }
    M[m].high_min = M[m].low_min = M[m].setup_min = UINT64_MAX;
    M[m].dir = 0;
    M[m].en = 0;
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(kStepPort[m]), kStepBit[m]), on_step,
                            (void *)(intptr_t)m);
  }
  for (int b = 0; b < 8; ++b)
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), b), on_porta, (void *)(intptr_t)b);
  const int vectors[] = {V_TIMER2_COMPA, V_TIMER1_COMPA, V_USART0_RX, V_USART0_UDRE,
                         V_TIMER3_COMPA, V_TIMER4_COMPA, V_TIMER5_COMPA};
  for (size_t i = 0; i < sizeof vectors / sizeof *vectors; ++i) {
    avr_irq_t *irq = avr_get_interrupt_irq(avr, (uint8_t)vectors[i]);
    if (irq) avr_irq_register_notify(irq + AVR_INT_IRQ_RUNNING, on_vector, (void *)(intptr_t)vectors[i]);
  }
  avr_irq_register_notify(avr_iomem_getirq(avr, GPIOR0_ADDR, "gpior0", AVR_IOMEM_IRQ_ALL), on_marker, NULL);
  drive_demo(pattern, level);

  /* USART0 <-> a pty of our own, served from this (the simulation) thread: simavr's uart_pty
     part raises the UART's IRQs from its own thread (unsafe: input stalled under load). */
  if (!g_uart0) {
    fprintf(stderr, "USART0 not found\n");
    return 1;
  }
  char slave[256];
  {
    int s_fd;
    if (openpty(&g_pty_master, &s_fd, slave, NULL, NULL) < 0) {
      fprintf(stderr, "cannot create a pty: %s\n", strerror(errno));
      return 1;
    }
    struct termios tio;
    tcgetattr(s_fd, &tio);
    cfmakeraw(&tio);
    tcsetattr(s_fd, TCSANOW, &tio);
    close(s_fd); /* the host opens it by name; EIO on the master until then is expected */
    fcntl(g_pty_master, F_SETFL, fcntl(g_pty_master, F_GETFL) | O_NONBLOCK);
  }
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_out, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), on_uart_in, NULL);

  if (use_stdin) {
    pthread_t th;
    pthread_create(&th, NULL, stdin_thread, NULL);
    pthread_detach(th);
  }

  fprintf(out, "{\"event\":\"ready\",\"pty\":\"%s\",\"pid\":%d,\"elf\":\"%s\",\"f_cpu\":%u,\"pose_socket\":%s%s%s,"
          "\"plant\":%s,\"realtime\":%s}\n", slave, (int)getpid(), elf, F_CPU,
          pose_path ? "\"" : "", pose_path ? pose_path : "null", pose_path ? "\"" : "", g_have_plant ? "true" : "false",
          g_realtime ? "true" : "false");
  fflush(out);

  const uint64_t stop_at = ms > 0 ? (uint64_t)(ms * (F_CPU / 1000.0)) : UINT64_MAX;
  int state = cpu_Running;
  const double wall0 = wall_now();
  uint64_t pace_cycle0 = avr->cycle;
  double pace_wall0 = wall0;
  g_pose_flush_wall = wall0;
  while (!g_stop && avr->cycle < stop_at) {
    for (int i = 0; i < 2000 && avr->cycle < stop_at; ++i) {
      /* simavr 1.6: an interrupt raised while a handler ran (I = 0) leaves the core asleep
         after `sleep` until some other interrupt is raised; wake it as the chip would. */
      if (avr->state == cpu_Sleeping && avr->sreg[S_I] && avr_has_pending_interrupts(avr)) {
        avr->state = cpu_Running;
        g_wakeups_fixed++;
      }
      for (int k = 0; k < g_nmeas; ++k) {
        measure_t *me = &g_meas[k];
        if (me->active) {
          const uint16_t sp = (uint16_t)(avr->data[0x5D] | (avr->data[0x5E] << 8));
          if (avr->pc == me->ret_pc && sp == me->ret_sp) {
            me->active = 0;
            stat_add(&me->st, avr->cycle - me->start - (g_isr_cycles - me->isr0), 1);
          }
        } else if (avr->pc == me->pc) {
          const uint16_t sp = (uint16_t)(avr->data[0x5D] | (avr->data[0x5E] << 8));
          me->ret_pc = 2u * (((uint32_t)avr->data[sp + 1] << 16) | ((uint32_t)avr->data[sp + 2] << 8) | avr->data[sp + 3]);
          me->ret_sp = (uint16_t)(sp + 3);
          me->start = avr->cycle;
          me->isr0 = g_isr_cycles;
          me->active = 1;
        }
      }
      state = avr_run(avr);
      if (state == cpu_Done || state == cpu_Crashed) break;
    }
    if (state == cpu_Done || state == cpu_Crashed) break;
    pty_service();
    plant_advance(avr->cycle);
    pose_accept();
    if (g_pose_n) {
      const double w = wall_now();
      if (g_realtime || w - g_pose_flush_wall > 0.002) pose_flush();
    }
    if (g_realtime) {
      /* pace: simulated time never runs ahead of wall time (behind by > 0.2 s: do not catch up) */
      const double sim = (double)(avr->cycle - pace_cycle0) / F_CPU;
      const double w = wall_now() - pace_wall0;
      if (sim > w + 0.0005) {
        struct timespec ts = {0, (long)((sim - w) * 1e9)};
        nanosleep(&ts, NULL);
      } else if (w - sim > 0.2) {
        pace_cycle0 = avr->cycle;
        pace_wall0 = wall_now();
      }
    }
    if (g_req_pattern >= 0) {
      drive_demo(g_req_pattern, g_req_level);
      g_req_pattern = -1;
    }
    if (g_req_summary) {
      g_req_summary = 0;
      summary(out, "summary");
    }
  }
  pose_flush();
  if (state == cpu_Crashed) fprintf(stderr, "wristctl-pil: the firmware crashed at cycle %llu\n",
                                    (unsigned long long)avr->cycle);
  summary(out, "final");
  if (summary_path) {
    FILE *f = fopen(summary_path, "w");
    if (f) {
      summary(f, "final");
      fclose(f);
    }
  }
  if (g_logf) fclose(g_logf);
  pose_remove();
  fflush(NULL);
  _exit(state == cpu_Crashed ? 3 : 0); /* never uart_pty_stop(): it can hang in pthread_join */
}
