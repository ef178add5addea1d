/* A Cyclone DDS (C API, Debian's cyclonedds 0.10) peer of the socialdrive nodes, on types that
 * `idlc` made from the IDL our code generator emits from the .msg files (tests/peers/mod.rs
 * builds it). Modes, each printing one JSON line on stdout at the end:
 *
 *   brake N TIMEOUT_S BRAKE_MPS2   reads rt/simulator/vehicle_states and answers every state
 *                                  with a full-braking ControlCommand on rt/planner/control
 *                                  stamped with the state's stamp and frame_id (a planner;
 *                                  a state re-sent while the simulator waits is answered
 *                                  again and reported once);
 *                                  prints per state the AV's speed, vehicle count and stamp.
 *   listen N TIMEOUT_S             reads states and control until N states came (a player's
 *                                  audience); prints per state stamp, count and the sums of
 *                                  x, y and speed, per command stamp, acceleration, steering.
 *   publish N TIMEOUT_S            once a reader of both topics matched, writes N commands and
 *                                  N state arrays whose every field depends on the index i
 *                                  (the values of tests/peers/mod.rs `peer_control` and
 *                                  `peer_states`), waits for acknowledgements (a recorder's
 *                                  source); prints how many it wrote.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "dds/dds.h"
#include "socialdrive_msgs/msg/ControlCommand.h"
#include "socialdrive_msgs/msg/VehicleStateArray.h"

typedef socialdrive_msgs_msg_dds__VehicleStateArray_ States;
typedef socialdrive_msgs_msg_dds__VehicleState_ Vehicle;
typedef socialdrive_msgs_msg_dds__ControlCommand_ Command;

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static void fail(const char *what, dds_return_t rc) {
  fprintf(stderr, "cyclone peer: %s: %s\n", what, dds_strretcode(rc));
  exit(2);
}

static dds_entity_t check(const char *what, dds_entity_t e) {
  if (e < 0) fail(what, e);
  return e;
}

static unsigned long long stamp_ns(const States *s) {
  return (unsigned long long)s->header.stamp.sec * 1000000000ull + s->header.stamp.nanosec;
}

/* Growable output buffer for the JSON line. */
typedef struct { char *p; size_t len, cap; } Buf;
static void put(Buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
#include <stdarg.h>
static void put(Buf *b, const char *fmt, ...) {
  for (;;) {
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(b->p ? b->p + b->len : NULL, b->p ? b->cap - b->len : 0, fmt, ap);
    va_end(ap);
    if (b->p && (size_t)n < b->cap - b->len) { b->len += (size_t)n; return; }
    b->cap = (b->cap + (size_t)n + 1) * 2;
    b->p = realloc(b->p, b->cap);
  }
}

/* Answers a state with full braking, stamped and framed as the state. */
static void brake_answer(dds_entity_t writer, const States *s, double brake) {
  Command c;
  memset(&c, 0, sizeof c);
  c.header.stamp = s->header.stamp;
  c.header.frame_id = s->header.frame_id;
  c.acceleration = -brake;
  c.steering = 0.0;
  dds_return_t w = dds_write(writer, &c);
  if (w < 0) fail("write", w);
}

int main(int argc, char **argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: %s brake N TIMEOUT_S BRAKE | listen N TIMEOUT_S | publish N TIMEOUT_S\n", argv[0]);
    return 2;
  }
  const char *mode = argv[1];
  long n = atol(argv[2]);
  double timeout = atof(argv[3]);
  double brake = argc > 4 ? atof(argv[4]) : 0.0;

  dds_entity_t dp = check("participant", dds_create_participant(DDS_DOMAIN_DEFAULT, NULL, NULL));
  dds_qos_t *qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, strcmp(mode, "brake") == 0 ? 10 : 1000);
  dds_entity_t states_topic = check("states topic",
      dds_create_topic(dp, &socialdrive_msgs_msg_dds__VehicleStateArray__desc, "rt/simulator/vehicle_states", qos, NULL));
  dds_entity_t control_topic = check("control topic",
      dds_create_topic(dp, &socialdrive_msgs_msg_dds__ControlCommand__desc, "rt/planner/control", qos, NULL));
  Buf out = {0};
  double end = now_s() + timeout;

  if (strcmp(mode, "brake") == 0) {
    dds_entity_t reader = check("states reader", dds_create_reader(dp, states_topic, qos, NULL));
    dds_entity_t writer = check("control writer", dds_create_writer(dp, control_topic, qos, NULL));
    Buf speeds = {0}, counts = {0}, stamps = {0}, frames = {0};
    char first_frame[256] = "";
    long got = 0;
    unsigned long long previous = ~0ull;
    while (got < n && now_s() < end) {
      void *samples[1] = {NULL};
      dds_sample_info_t info[1];
      dds_return_t k = dds_take(reader, samples, info, 1, 1);
      if (k < 0) fail("take", k);
      if (k == 0) { dds_sleepfor(DDS_USECS(500)); continue; }
      if (info[0].valid_data) {
        const States *s = samples[0];
        brake_answer(writer, s, brake);
        /* A state the simulator re-sent while it waited: answered again, reported once. */
        if (stamp_ns(s) == previous) { dds_return_loan(reader, samples, k); continue; }
        previous = stamp_ns(s);
        const char *sep = got ? "," : "";
        double av = 0.0;
        int have_av = 0;
        for (uint32_t i = 0; i < s->vehicles._length; i++) {
          if (s->vehicles._buffer[i].role == 0) { av = s->vehicles._buffer[i].speed; have_av = 1; break; }
        }
        if (have_av) put(&speeds, "%s%.17g", sep, av); else put(&speeds, "%snull", sep);
        put(&counts, "%s%u", sep, s->vehicles._length);
        put(&stamps, "%s%llu", sep, stamp_ns(s));
        if (got == 0) {
          snprintf(first_frame, sizeof first_frame, "%s", s->header.frame_id);
          put(&frames, "\"%s\"", s->header.frame_id);
        } else if (strcmp(first_frame, s->header.frame_id) != 0) {
          put(&frames, ",\"%s\"", s->header.frame_id);
        }
        got++;
      }
      dds_return_loan(reader, samples, k);
    }
    /* The last answer must outlive us: deleted the moment it was written, a datagram lost on a
     * busy machine could not be repaired and the simulator would wait in vain. Until the
     * simulator acknowledged everything, for at most 3 s, answer whatever it re-sends. */
    for (double linger = now_s(); now_s() - linger < 3.0;) {
      void *samples[1] = {NULL};
      dds_sample_info_t info[1];
      dds_return_t k;
      while ((k = dds_take(reader, samples, info, 1, 1)) > 0) {
        if (info[0].valid_data) brake_answer(writer, samples[0], brake);
        dds_return_loan(reader, samples, k);
        samples[0] = NULL;
      }
      if (dds_wait_for_acks(writer, DDS_MSECS(20)) == DDS_RETCODE_OK) break;
    }
    put(&out, "{\"received\":%ld,\"speeds\":[%s],\"counts\":[%s],\"stamps\":[%s],\"frame_ids\":[%s]}", got,
        speeds.p ? speeds.p : "", counts.p ? counts.p : "", stamps.p ? stamps.p : "", frames.p ? frames.p : "");
  } else if (strcmp(mode, "listen") == 0) {
    dds_entity_t sr = check("states reader", dds_create_reader(dp, states_topic, qos, NULL));
    dds_entity_t cr = check("control reader", dds_create_reader(dp, control_topic, qos, NULL));
    Buf st = {0}, co = {0};
    long got = 0, commands = 0;
    double drain_until = -1.0;
    while (now_s() < end && (drain_until < 0 || now_s() < drain_until)) {
      void *samples[16] = {NULL};
      dds_sample_info_t info[16];
      int idle = 1;
      dds_return_t k = dds_take(sr, samples, info, 16, 16);
      if (k < 0) fail("take states", k);
      for (int j = 0; j < k; j++) {
        if (!info[j].valid_data) continue;
        const States *s = samples[j];
        double sx = 0, sy = 0, sv = 0;
        for (uint32_t i = 0; i < s->vehicles._length; i++) {
          const Vehicle *v = &s->vehicles._buffer[i];
          sx += v->x;
          sy += v->y;
          sv += v->speed;
        }
        put(&st, "%s[%llu,%u,%.17g,%.17g,%.17g]", got ? "," : "", stamp_ns(s), s->vehicles._length, sx, sy, sv);
        got++;
      }
      if (k > 0) { dds_return_loan(sr, samples, k); idle = 0; }
      k = dds_take(cr, samples, info, 16, 16);
      if (k < 0) fail("take control", k);
      for (int j = 0; j < k; j++) {
        if (!info[j].valid_data) continue;
        const Command *c = samples[j];
        put(&co, "%s[%llu,%.17g,%.17g]", commands ? "," : "",
            (unsigned long long)c->header.stamp.sec * 1000000000ull + c->header.stamp.nanosec, c->acceleration,
            c->steering);
        commands++;
      }
      if (k > 0) { dds_return_loan(cr, samples, k); idle = 0; }
      /* Every state came: a moment longer for the last commands. */
      if (got >= n && drain_until < 0) drain_until = now_s() + 0.5;
      if (idle) dds_sleepfor(DDS_USECS(500));
    }
    put(&out, "{\"received\":%ld,\"states\":[%s],\"controls\":[%s]}", got, st.p ? st.p : "", co.p ? co.p : "");
  } else if (strcmp(mode, "publish") == 0) {
    dds_qos_t *wq = dds_create_qos();
    dds_copy_qos(wq, qos);
    dds_qset_history(wq, DDS_HISTORY_KEEP_ALL, 0);
    dds_entity_t sw = check("states writer", dds_create_writer(dp, states_topic, wq, NULL));
    dds_entity_t cw = check("control writer", dds_create_writer(dp, control_topic, wq, NULL));
    for (;;) {
      dds_publication_matched_status_t a, b;
      dds_get_publication_matched_status(sw, &a);
      dds_get_publication_matched_status(cw, &b);
      if (a.current_count > 0 && b.current_count > 0) break;
      if (now_s() > end) { fprintf(stderr, "cyclone peer: no reader matched\n"); return 3; }
      dds_sleepfor(DDS_MSECS(10));
    }
    /* The reader's side matches our writers a moment later. */
    dds_sleepfor(DDS_MSECS(500));
    long sent = 0;
    for (long i = 0; i < n; i++) {
      char frame[32];
      snprintf(frame, sizeof frame, "map%ld", i);
      Command c;
      memset(&c, 0, sizeof c);
      c.header.stamp.sec = (int32_t)i;
      c.header.stamp.nanosec = 500000000u;
      c.header.frame_id = frame;
      c.acceleration = (double)i * 0.5 - 2.0;
      c.steering = (double)i * -0.125;
      Vehicle v[8];
      uint32_t count = (uint32_t)(i % 5);
      for (uint32_t k = 0; k < count; k++) {
        v[k].id = k;
        v[k].role = k != 0;
        v[k].x = (double)i * 0.1 + (double)k;
        v[k].y = -(double)k;
        v[k].vx = 1.0;
        v[k].vy = 0.5;
        v[k].heading = 0.25;
        v[k].speed = 9.0;
        v[k].length = 5.0;
        v[k].width = 2.0;
      }
      States s;
      memset(&s, 0, sizeof s);
      s.header.stamp.sec = (int32_t)i;
      s.header.stamp.nanosec = 7;
      s.header.frame_id = "intersection";
      s.vehicles._maximum = count;
      s.vehicles._length = count;
      s.vehicles._buffer = v;
      s.vehicles._release = false;
      dds_return_t w = dds_write(cw, &c);
      if (w < 0) fail("write control", w);
      w = dds_write(sw, &s);
      if (w < 0) fail("write states", w);
      sent++;
      dds_sleepfor(DDS_MSECS(2));
    }
    /* Until every matched reader acknowledged everything, or none is left (a recorder leaves
     * once it has what it wanted), for at most 3 s. */
    int acked = 0;
    for (double acks_from = now_s(); !acked && now_s() - acks_from < 3.0;) {
      acked = dds_wait_for_acks(sw, DDS_MSECS(100)) == DDS_RETCODE_OK && dds_wait_for_acks(cw, DDS_MSECS(100)) == DDS_RETCODE_OK;
      dds_publication_matched_status_t a, b;
      dds_get_publication_matched_status(sw, &a);
      dds_get_publication_matched_status(cw, &b);
      if (a.current_count == 0 && b.current_count == 0) break;
    }
    put(&out, "{\"sent\":%ld,\"acked\":%s}", sent, acked ? "true" : "false");
  } else {
    fprintf(stderr, "cyclone peer: unknown mode %s\n", mode);
    return 2;
  }
  printf("%s\n", out.p ? out.p : "{}");
  fflush(stdout);
  dds_delete(dp);
  return 0;
}
