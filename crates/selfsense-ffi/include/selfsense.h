/*
 * selfsense.h: the C ABI of the fused capacitive self-sensing pipeline (selfsense-ffi).
 *
 * ADC codes of the two channels (Vnet: the drive at the network input, Vm: across the
 * measuring resistor) go in as interleaved int16 pairs; every window of `window_length`
 * samples (one every `hop` samples) is demodulated, solved for the transducer
 * capacitance Ca, low-pass filtered and, with a controller, turned into the HV command.
 * One record per window comes out.
 *
 * C99; usable from C++ (Arduino/Teensyduino sketches). Link libselfsense_ffi.a (built by
 * `cargo rustc -p selfsense-ffi --release --lib --crate-type staticlib`, or for a Teensy
 * by scripts/ffi.sh; see docs/c-abi.md).
 *
 * Conventions:
 *   - Units are SI: Hz, s, V, ohm, F.
 *   - Every function that can fail returns an `int` status: SS_OK (0) or a negative
 *     SS_ERR_* code; ss_status_message() describes a code, and the messages of
 *     ss_pipeline_new() and ss_pipeline_last_error() name the parameter at fault.
 *   - Every pointer is checked for NULL; nothing aborts or unwinds on bad input.
 *   - Memory is allocated in ss_pipeline_new() only (the C heap on bare metal);
 *     processing never allocates. Handles are independent (no global state): one handle
 *     must not be used by two threads (or a thread and an interrupt) at once.
 *   - Enumerated fields are uint32_t, not enum types, so the layout does not depend on
 *     the compiler's enum size (-fshort-enums, the default of some ARM toolchains).
 */
#ifndef SELFSENSE_H
#define SELFSENSE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The version of this ABI; compare with ss_abi_version() of the linked library. */
#define SS_ABI_VERSION 1

/* Status codes returned by the functions below. */
enum ss_status {
    SS_OK = 0,               /* success */
    SS_ERR_NULL = -1,        /* a required pointer argument is NULL */
    SS_ERR_CONFIG = -2,      /* a configuration value is out of range (message names it) */
    SS_ERR_CAPACITY = -3,    /* the record buffer is too small: nothing was processed */
    SS_ERR_INPUT = -4,       /* misaligned/oversized/overlapping buffers or rejected samples */
    SS_ERR_ALLOC = -5,       /* memory for the pipeline could not be allocated */
    SS_ERR_UNSUPPORTED = -6, /* a valid option this build of the core does not have */
    SS_ERR_INTERNAL = -7     /* internal error (a caught panic): please report it */
};

/* Demodulator (ss_config.algorithm). */
enum ss_algorithm {
    SS_ALGORITHM_IQ = 0,       /* table-driven I/Q, double precision (the fast path) */
    SS_ALGORITHM_GOERTZEL = 1, /* Goertzel recursion (no table) */
    SS_ALGORITHM_IQ_F32 = 2,   /* I/Q in float: SS_ERR_UNSUPPORTED where the core lacks it */
    SS_ALGORITHM_IQ_Q15 = 3    /* I/Q in Q15: SS_ERR_UNSUPPORTED where the core lacks it */
};

/* Window function of the demodulator (ss_config.window); periodic forms. */
enum ss_window {
    SS_WINDOW_RECT = 0,            /* rectangular: exact with whole cycles per window */
    SS_WINDOW_HANN = 1,            /* Hann */
    SS_WINDOW_HAMMING = 2,         /* Hamming */
    SS_WINDOW_BLACKMAN = 3,        /* Blackman */
    SS_WINDOW_BLACKMAN_HARRIS = 4, /* Blackman-Harris, 4 terms */
    SS_WINDOW_FLATTOP = 5,         /* flat-top */
    SS_WINDOW_KAISER = 6           /* Kaiser of shape ss_config.window_beta */
};

/* Capacitance solver (ss_config.method). */
enum ss_method {
    SS_METHOD_PHASOR_RS = 0, /* complex inversion for Ca and Rs (lossless dielectric) */
    SS_METHOD_PHASOR_RP = 1, /* complex inversion for Ca and Rp (circuit.rs known) */
    SS_METHOD_A1_EXACT = 2,  /* corrected A1 equations, exact supply impedance */
    SS_METHOD_A1 = 3,        /* A1 approximation (A1-3 and A1-7 corrected) */
    SS_METHOD_A1_PRINTED = 4 /* A1 equations exactly as printed */
};

/* The sensing network. */
typedef struct ss_circuit {
    double rm; /* measuring resistor Rm, ohm (0 < rm < inf) */
    double ct; /* transient-suppression capacitor Ct, F (0 < ct < inf) */
    double rs; /* electrode series resistance Rs, ohm (0 <= rs < inf) */
    double rp; /* dielectric parallel resistance Rp, ohm (0 < rp <= inf; INFINITY: lossless) */
} ss_circuit;

/* The HV supply's output network as the sensing tone sees it. */
typedef struct ss_supply {
    double rps;      /* series resistance in front of the filter capacitor, ohm (>= 0) */
    double rpp;      /* parallel (bleeder) resistance, ohm (0 < rpp <= inf) */
    double cf;       /* output filter capacitor, F (0 < cf < inf) */
    double r_source; /* output resistance of the HV source, ohm (0 < r_source <= inf) */
} ss_supply;

/*
 * Everything a pipeline is built from. Fill it with ss_config_default() and change
 * what differs. The channels carry ADC codes and no analogue chain is de-embedded: both
 * channels must have the same volts per code and no phase shift between them (Ca depends
 * on their ratio only; the record's phasors are in codes).
 */
typedef struct ss_config {
    double fs;              /* ADC sample rate (per channel), Hz */
    double f;               /* sensing frequency, Hz (0 < f < fs/2) */
    uint32_t window_length; /* demodulation window, samples (2 <= window_length <= 2^24) */
    uint32_t hop;           /* samples between window starts (1 <= hop <= window_length) */
    uint32_t algorithm;     /* an SS_ALGORITHM_* value */
    uint32_t window;        /* an SS_WINDOW_* value */
    double window_beta;     /* Kaiser shape beta (0..100), used by SS_WINDOW_KAISER only */
    ss_circuit circuit;     /* default: the seed board's */
    ss_supply supply;       /* default: the seed board's */
    uint32_t method;        /* an SS_METHOD_* value */
    int32_t has_pid;        /* nonzero: run the PID controller below on the filtered Ca */
    double filter_cutoff;   /* first-order low-pass on Ca, Hz (<= 0 or NaN: none) */
    double kp;              /* proportional gain, V/F */
    double ki;              /* integral gain, V/(F s) */
    double kd;              /* derivative gain, V s/F */
    double out_min;         /* lower command limit, V (may be -INFINITY) */
    double out_max;         /* upper command limit, V (may be INFINITY) */
    double setpoint;        /* initial setpoint, F (NaN: none; the controller holds) */
} ss_config;

/*
 * One window's record: field for field the core's WindowRecord, thirteen doubles.
 * `status` and `faults` are integers stored as doubles.
 */
typedef struct ss_record {
    double vnet_re;    /* Vnet phasor, real part, codes (peak) */
    double vnet_im;    /* Vnet phasor, imaginary part, codes */
    double vm_re;      /* Vm phasor, real part, codes */
    double vm_im;      /* Vm phasor, imaginary part, codes */
    double ca;         /* transducer capacitance, F (NaN when the solve failed) */
    double rs;         /* electrode resistance, ohm (estimated or the circuit's, by method) */
    double rp;         /* dielectric parallel resistance, ohm (INFINITY for lossless methods) */
    double x;          /* controlled variable (Ca, F) */
    double x_filtered; /* after the low-pass, F */
    double command;    /* controller command, V (NaN without a controller) */
    double setpoint;   /* setpoint used, F */
    double status;     /* solver status (low byte, 0 = ok) + 256 * PID flags */
    double faults;     /* health monitor fault word (0: no monitor in this ABI) */
} ss_record;

/* Compile-time checks of the layout the library was built with (C99: no static_assert). */
typedef char ss_check_double_is_8_bytes[(sizeof(double) == 8) ? 1 : -1];
typedef char ss_check_record_is_13_doubles[(sizeof(ss_record) == 13 * 8) ? 1 : -1];
typedef char ss_check_config_is_168_bytes[(sizeof(ss_config) == 168) ? 1 : -1];

/* An opaque pipeline handle. */
typedef struct ss_pipeline ss_pipeline;

/* The ABI version the library implements (SS_ABI_VERSION of the header it was built with). */
uint32_t ss_abi_version(void);

/*
 * Fill *cfg with the defaults for sample rate `fs` (Hz), tone `f` (Hz) and window
 * `window_length` (samples): hop = window_length (one update per window, fs/hop Hz), I/Q
 * demodulation, rectangular window, the seed board's circuit and supply, the phasor solve
 * for Ca and Rs, no filter, no controller (gains 0, limits -/+INFINITY), setpoint NaN.
 * A NULL cfg is ignored. Nothing is validated here: ss_pipeline_new() does it.
 */
void ss_config_default(ss_config *cfg, double fs, double f, uint32_t window_length);

/*
 * Validate *cfg and build a pipeline into *out (set to NULL on failure). On failure the
 * message, naming the parameter at fault (e.g. "window_length = 1 is out of range:
 * requires 2 <= window_length <= 2^24 ..."), is written to `msg` (`msg_len` bytes,
 * NUL-terminated, cut to fit; msg may be NULL); on success msg gets "".
 * Returns SS_OK, SS_ERR_NULL, SS_ERR_CONFIG, SS_ERR_UNSUPPORTED, SS_ERR_ALLOC,
 * SS_ERR_INPUT (misaligned cfg or out) or SS_ERR_INTERNAL.
 */
int ss_pipeline_new(const ss_config *cfg, ss_pipeline **out, char *msg, size_t msg_len);

/* Free a pipeline; NULL is ignored. The handle is invalid afterwards. */
void ss_pipeline_free(ss_pipeline *p);

/*
 * Feed `pairs` interleaved (Vnet, Vm) code pairs: codes[2k] is Vnet, codes[2k + 1] is Vm
 * of sample k. Each window the block completes runs the whole chain and its record goes
 * to out[i]; *written gets their number (0 on failure). Blocks may have any length (the
 * state is carried over): e.g. one window's worth of pairs per call.
 *
 * `capacity` is the room in `out`, in records. When it is below
 * ss_pipeline_outputs_for(p, pairs), nothing is processed and SS_ERR_CAPACITY returns.
 * codes may be NULL only with pairs == 0, out only with capacity == 0.
 * Any failure leaves the pipeline as it was before the call (out may have been written
 * in part); ss_pipeline_last_error() says why.
 * Returns SS_OK, SS_ERR_NULL, SS_ERR_CAPACITY, SS_ERR_INPUT or SS_ERR_INTERNAL.
 */
int ss_pipeline_process_i16(ss_pipeline *p, const int16_t *codes, size_t pairs,
                            ss_record *out, size_t capacity, size_t *written);

/* Records that feeding `pairs` more code pairs completes (0 for a NULL p). */
size_t ss_pipeline_outputs_for(const ss_pipeline *p, size_t pairs);

/* Set the setpoint the controller tracks, F (NaN: hold the command). SS_OK or SS_ERR_NULL. */
int ss_pipeline_set_setpoint(ss_pipeline *p, double setpoint);

/* Copy the last window's record to *out. SS_OK, SS_ERR_NULL or SS_ERR_INPUT (misaligned). */
int ss_pipeline_last(const ss_pipeline *p, ss_record *out);

/* Forget the stream and the loop state (the setpoint is kept). SS_OK or SS_ERR_NULL. */
int ss_pipeline_reset(ss_pipeline *p);

/*
 * The message of the last failing call on p ("" after a success), naming the parameter
 * at fault, written to buf (len bytes, NUL-terminated, cut to fit; buf may be NULL with
 * len == 0). Returns the full message length in bytes as snprintf does (>= len: cut);
 * 0 for a NULL p.
 */
size_t ss_pipeline_last_error(const ss_pipeline *p, char *buf, size_t len);

/* A static NUL-terminated description of a status code; never NULL. */
const char *ss_status_message(int status);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* SELFSENSE_H */
