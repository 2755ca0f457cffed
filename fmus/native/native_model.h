/* The table a native FMU's generic FMI 2.0 wrapper (fmi2_model.c) runs from.
 *
 * fmus/native.py writes one model_table.c per model from the pythonfmu slave's
 * declarations (the same ones its modelDescription.xml is completed from): every
 * variable with its value reference (= its index here), type, causality and start
 * value, which kernel the model steps with, and how the kernel's output vector maps
 * to the outputs. Plain C99, no globals written at run time.
 */
#ifndef NATIVE_MODEL_H
#define NATIVE_MODEL_H

enum nm_type { NM_REAL, NM_INTEGER, NM_BOOLEAN, NM_STRING };
enum nm_causality { NM_PARAMETER, NM_INPUT, NM_OUTPUT, NM_LOCAL };
/* Model kinds: which step kernel of astftsmc_kernels.h the FMU runs. */
enum nm_kind { NM_PLANT, NM_QUATERNION, NM_CONTROLLER, NM_DISTURBANCE, NM_REFERENCE,
               NM_MULTIROTOR, NM_MIXER, NM_POSITION_LOOP, NM_TRAJECTORY };
/* A controller's state output: state[index], or a function of it. */
enum nm_transform { NM_STATE, NM_SUPER_TWISTING_GAIN, NM_TWICE_EPS };

#define NM_MAX_VARIABLES 160
#define NM_MAX_STRINGS 4
#define NM_STRING_CAPACITY 256
#define NM_MAX_OUTPUTS 24

typedef struct {
    const char *name;
    int type, causality;
    double start_real;          /* Real */
    int start_int;              /* Integer, Boolean */
    const char *start_string;   /* String */
    int string_slot;            /* String: its buffer in the instance, else -1 */
    int output_index;           /* output: its place in the output vector, else -1 */
} nm_variable;

typedef struct {
    int state_index, transform;
} nm_state_output;

/* One value of a preset (the Multirotor's vehicle sets): the variable it sets
 * unless the host set that one, and its value (Real: real; Boolean: real != 0;
 * String: string). */
typedef struct {
    int variable;
    double real;
    const char *string;
} nm_preset_value;

typedef struct {
    const char *model_name, *guid;
    int kind;
    int n_variables;
    const nm_variable *variables;
    int n_outputs;                          /* length of the output vector */
    /* controllers */
    int law;                                /* astftsmc law number */
    int sliding;                            /* 1: outputs s_* after u_* */
    int n_gains;                            /* the law's gains, in its NamedTuple order */
    const char *const *gains;
    const char *const *start_gains;         /* K1_phi0 .. or alpha_phi0 .. (3), or NULL */
    int n_state_outputs;
    const nm_state_output *state_outputs;
    /* presets, chosen by the String parameter preset_variable (the vehicle of the
     * Multirotor, Mixer and PositionLoop): preset k's n_preset_values values at
     * values[k * n_preset_values] */
    int preset_variable, n_presets, n_preset_values;
    const char *const *preset_names;
    const nm_preset_value *preset_values;
} nm_model;

extern const nm_model NM_MODEL;

#endif
