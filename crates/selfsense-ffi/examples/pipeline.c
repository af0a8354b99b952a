/*
 * The C ABI from C: the pipeline on a stream of int16 code pairs, and its error paths.
 * Built and run by tests/test_ffi.py against libselfsense_ffi.a:
 *
 *   cc -std=c99 -Wall -Wextra -Werror -pedantic -Iinclude examples/pipeline.c \
 *      libselfsense_ffi.a -lm -lpthread -ldl -o pipeline
 *
 *   pipeline run CODES FS F N CHUNK FILTER KP KI KD OUT_MIN OUT_MAX SETPOINT
 *       CODES: raw little-endian int16 (Vnet, Vm) pairs. Feeds them CHUNK pairs per call;
 *       before each call that completes windows it first offers one record too few (which
 *       must be refused and change nothing). Prints "capacity <status> <written>" for the
 *       refusals, "ca <i> <F>" and "command <i> <V>" per window, "windows <m>" at the end.
 *   pipeline errors [huge]
 *       Prints "case <name> <status> <message>" for every bad call, "usable ..." and
 *       "status <code> <message>" lines; with "huge" also a pipeline larger than a heap
 *       limited by the caller (setrlimit) can hold.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "selfsense.h"

static int fail(const char *what, int status, const char *msg) {
    fprintf(stderr, "%s: %d (%s) %s\n", what, status, ss_status_message(status), msg);
    return 1;
}

static int run(int argc, char **argv) {
    ss_config cfg;
    ss_pipeline *p = NULL;
    char msg[256];
    FILE *fh;
    long bytes;
    size_t pairs, chunk, done = 0, windows = 0;
    int16_t *codes;
    ss_record *out;
    int st;

    if (argc != 14) {
        fprintf(stderr, "usage: pipeline run CODES FS F N CHUNK FILTER KP KI KD OUT_MIN "
                        "OUT_MAX SETPOINT\n");
        return 2;
    }
    fh = fopen(argv[2], "rb");
    if (fh == NULL || fseek(fh, 0, SEEK_END) != 0 || (bytes = ftell(fh)) < 0) {
        fprintf(stderr, "cannot read %s\n", argv[2]);
        return 2;
    }
    rewind(fh);
    pairs = (size_t)bytes / 4;
    codes = (int16_t *)malloc(4 * pairs + 4);
    if (codes == NULL || fread(codes, 4, pairs, fh) != pairs) {
        fprintf(stderr, "cannot read %s\n", argv[2]);
        return 2;
    }
    fclose(fh);

    ss_config_default(&cfg, strtod(argv[3], NULL), strtod(argv[4], NULL),
                      (uint32_t)strtoul(argv[5], NULL, 10));
    chunk = (size_t)strtoul(argv[6], NULL, 10);
    cfg.filter_cutoff = strtod(argv[7], NULL);
    cfg.has_pid = 1;
    cfg.kp = strtod(argv[8], NULL);
    cfg.ki = strtod(argv[9], NULL);
    cfg.kd = strtod(argv[10], NULL);
    cfg.out_min = strtod(argv[11], NULL);
    cfg.out_max = strtod(argv[12], NULL);
    st = ss_pipeline_new(&cfg, &p, msg, sizeof msg);
    if (st != SS_OK) {
        return fail("ss_pipeline_new", st, msg);
    }
    st = ss_pipeline_set_setpoint(p, strtod(argv[13], NULL));
    if (st != SS_OK) {
        return fail("ss_pipeline_set_setpoint", st, "");
    }
    printf("abi %u %d\n", (unsigned)ss_abi_version(), SS_ABI_VERSION);
    printf("circuit %.17g %.17g %.17g %.17g\n", cfg.circuit.rm, cfg.circuit.ct, cfg.circuit.rs,
           cfg.circuit.rp);
    printf("supply %.17g %.17g %.17g %.17g\n", cfg.supply.rps, cfg.supply.rpp, cfg.supply.cf,
           cfg.supply.r_source);

    out = (ss_record *)malloc(sizeof(ss_record) * (chunk / cfg.hop + 2));
    if (out == NULL) {
        return 2;
    }
    while (done < pairs) {
        size_t k = pairs - done < chunk ? pairs - done : chunk;
        size_t m = ss_pipeline_outputs_for(p, k);
        size_t written = 12345, i;
        if (m > 0) {
            st = ss_pipeline_process_i16(p, codes + 2 * done, k, out, m - 1, &written);
            printf("capacity %d %lu\n", st, (unsigned long)written);
        }
        st = ss_pipeline_process_i16(p, codes + 2 * done, k, out, m, &written);
        if (st != SS_OK || written != m) {
            ss_pipeline_last_error(p, msg, sizeof msg);
            return fail("ss_pipeline_process_i16", st, msg);
        }
        for (i = 0; i < written; i++) {
            printf("ca %lu %.17g\n", (unsigned long)(windows + i), out[i].ca);
            printf("command %lu %.17g\n", (unsigned long)(windows + i), out[i].command);
        }
        windows += written;
        done += k;
    }
    printf("windows %lu\n", (unsigned long)windows);
    ss_pipeline_free(p);
    free(out);
    free(codes);
    return 0;
}

/* A pipeline from cfg: "case <name> <status> <message>"; frees a pipeline that builds. */
static void try_new(const char *name, const ss_config *cfg) {
    ss_pipeline *p = NULL;
    char msg[256];
    int st = ss_pipeline_new(cfg, &p, msg, sizeof msg);
    printf("case %s %d %s\n", name, st, msg);
    ss_pipeline_free(p);
}

/* "case <name> <status> <written> <last error>" of one process call on p. */
static void try_process(const char *name, ss_pipeline *p, const int16_t *codes, size_t pairs,
                        ss_record *out, size_t capacity, size_t *written) {
    char msg[256];
    int st = ss_pipeline_process_i16(p, codes, pairs, out, capacity, written);
    ss_pipeline_last_error(p, msg, sizeof msg);
    printf("case %s %d %lu %s\n", name, st, written ? (unsigned long)*written : 0ul, msg);
}

static int errors(int huge) {
    enum { N = 400, PAIRS = 2 * N };
    static int16_t codes[2 * PAIRS];
    ss_record out[2], fresh[2];
    ss_config base, c;
    ss_pipeline *p = NULL, *q = NULL;
    size_t written = 0, len, k;
    char msg[256], small[8];
    int st, s;

    /* a 1 kHz tone at 40 kHz in both channels (Vm leading, smaller) */
    for (k = 0; k < PAIRS; k++) {
        double ph = 2.0 * 3.14159265358979323846 * 1e3 / 40e3 * (double)k;
        codes[2 * k] = (int16_t)lround(12000.0 * cos(ph));
        codes[2 * k + 1] = (int16_t)lround(75.5 * cos(ph) - 949.6 * sin(ph));
    }
    ss_config_default(NULL, 40e3, 1e3, N); /* ignored */
    ss_config_default(&base, 40e3, 1e3, N);

    printf("case new_null_cfg %d\n", ss_pipeline_new(NULL, &p, NULL, 0));
    printf("case new_null_out %d\n", ss_pipeline_new(&base, NULL, NULL, 0));
    c = base;
    c.window_length = 1;
    try_new("window_length_1", &c);
    c = base;
    c.f = c.fs / 2.0;
    try_new("f_nyquist", &c);
    c = base;
    c.hop = 0;
    try_new("hop_0", &c);
    c = base;
    c.algorithm = 99;
    try_new("algorithm_99", &c);
    c = base;
    c.algorithm = SS_ALGORITHM_IQ_F32;
    try_new("algorithm_iq_f32", &c);
    c = base;
    c.algorithm = SS_ALGORITHM_IQ_Q15;
    try_new("algorithm_iq_q15", &c);
    c = base;
    c.method = 99;
    try_new("method_99", &c);
    c = base;
    c.circuit.rm = -1.0;
    try_new("rm_negative", &c);
    c = base;
    c.filter_cutoff = INFINITY;
    try_new("filter_cutoff_inf", &c);
    c = base;
    c.has_pid = 1;
    c.out_min = 10.0;
    c.out_max = 0.0;
    try_new("out_max_below_out_min", &c);
    if (huge) {
        /* 2^24-sample windows: 671 MB of tables, refused up front on a smaller heap (run
           it under a memory limit: without one it would be built) */
        c = base;
        c.window_length = 1u << 24;
        c.hop = c.window_length;
        try_new("window_length_huge", &c);
    }
    /* the message cut to a small buffer, NUL-terminated; the full length returned */
    c = base;
    c.window_length = 1;
    st = ss_pipeline_new(&c, &p, small, sizeof small);
    len = strlen(small);
    printf("case truncated %d %lu %s\n", st, (unsigned long)len, small);

    st = ss_pipeline_new(&base, &p, msg, sizeof msg);
    if (st != SS_OK) {
        return fail("ss_pipeline_new", st, msg);
    }
    printf("case process_null_p %d\n",
           ss_pipeline_process_i16(NULL, codes, PAIRS, out, 2, &written));
    try_process("process_null_codes", p, NULL, PAIRS, out, 2, &written);
    try_process("process_null_out", p, codes, PAIRS, NULL, 2, &written);
    try_process("process_null_written", p, codes, PAIRS, out, 2, NULL);
    try_process("process_capacity", p, codes, PAIRS, out, 1, &written);
    len = ss_pipeline_last_error(p, NULL, 0);
    printf("case last_error_length %lu %lu\n", (unsigned long)len,
           (unsigned long)ss_pipeline_last_error(p, small, sizeof small));
    printf("case outputs_for %lu %lu\n", (unsigned long)ss_pipeline_outputs_for(p, PAIRS),
           (unsigned long)ss_pipeline_outputs_for(NULL, PAIRS));

    /* after every refusal the pipeline runs as a fresh one */
    try_process("usable", p, codes, PAIRS, out, 2, &written);
    st = ss_pipeline_new(&base, &q, msg, sizeof msg);
    if (st != SS_OK) {
        return fail("ss_pipeline_new", st, msg);
    }
    st = ss_pipeline_process_i16(q, codes, PAIRS, fresh, 2, &written);
    printf("case fresh %d %lu %d %.17g\n", st, (unsigned long)written,
           memcmp(out, fresh, sizeof out) == 0, fresh[1].ca);
    st = ss_pipeline_set_setpoint(p, 1e-10);
    printf("case setpoint %d %d\n", st, ss_pipeline_set_setpoint(NULL, 1e-10));
    st = ss_pipeline_last(p, fresh);
    printf("case last %d %d %d %d\n", st, memcmp(&fresh[0], &out[1], sizeof out[1]) == 0,
           ss_pipeline_last(NULL, fresh), ss_pipeline_last(p, NULL));
    st = ss_pipeline_reset(p);
    printf("case reset %d %d %lu\n", st, ss_pipeline_reset(NULL),
           (unsigned long)ss_pipeline_outputs_for(p, N - 1));
    ss_pipeline_free(p);
    ss_pipeline_free(q);
    ss_pipeline_free(NULL);

    for (s = SS_ERR_INTERNAL; s <= SS_OK; s++) {
        printf("status %d %s\n", s, ss_status_message(s));
    }
    printf("status 99 %s\n", ss_status_message(99));
    printf("abi %u %d %lu %lu\n", (unsigned)ss_abi_version(), SS_ABI_VERSION,
           (unsigned long)sizeof(ss_record), (unsigned long)sizeof(ss_config));
    return 0;
}

int main(int argc, char **argv) {
    if (argc >= 2 && strcmp(argv[1], "run") == 0) {
        return run(argc, argv);
    }
    if (argc >= 2 && strcmp(argv[1], "errors") == 0) {
        return errors(argc == 3 && strcmp(argv[2], "huge") == 0);
    }
    fprintf(stderr, "usage: pipeline run ... | pipeline errors [huge]\n");
    return 2;
}
