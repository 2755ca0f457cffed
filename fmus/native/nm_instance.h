/* The instance of a native FMU, shared by the generic FMI 2.0 wrapper (fmi2_model.c)
 * and the code of the vehicle stack's model kinds (vehicle_models.c). Private to the
 * wrapper: a host sees only the FMI 2.0 API. Nothing here names an FMI function
 * (fmi2_model.c may be compiled with an FMI2_FUNCTION_PREFIX).
 */
#ifndef NM_INSTANCE_H
#define NM_INSTANCE_H

#include <stdarg.h>

#include "fmi2Functions.h"
#include "astftsmc_kernels.h"
#include "native_model.h"

#define N_CONTROLLER_INPUTS 15
#define MESSAGE_SIZE 1024
#define NM_VEHICLE_INDEX 64

enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED, MODE_ERROR };

/* Everything that changes while the FMU runs: what fmi2GetFMUstate copies. */
typedef struct {
    int mode;
    int initialized;                     /* exitInitializationMode succeeded */
    double real[NM_MAX_VARIABLES];       /* by value reference: Real variables */
    int integer[NM_MAX_VARIABLES];       /* Integer and Boolean variables */
    char string[NM_MAX_STRINGS][NM_STRING_CAPACITY];
    double start_time, time;
    double x[ASTF_MAX_STATE];            /* plant, quaternion plant or controller state */
    double angles[3];                    /* quaternion plant: unwrapped Euler angles */
    double J[3];
    double params[ASTFTSMC_MAX_PARAMETERS];
    double profiles[6 * ASTF_PROFILE_SIZE];
    double harmonics[12];
    double last_inputs[N_CONTROLLER_INPUTS], t_last;
    int stopped;                         /* the plant stopped at gimbal lock */
    char stop_reason[MESSAGE_SIZE];
    double out[NM_MAX_OUTPUTS];
    int out_valid;
    double torque_out[3];                /* controller: u of the last output evaluation */
    int torque_out_valid;                /* ... since the last step */
    double mr_params[ASTF_MULTIROTOR_PARAMETERS];   /* Multirotor: the flat parameters */
    unsigned char given[NM_MAX_VARIABLES];  /* set by the host: wins over a preset */
    double table[ASTF_MIXER_TABLE];      /* Mixer: its allocation table; Trajectory: its
                                          * table (trajectories.table); PositionLoop:
                                          * its flat parameters */
} nm_data;

/* Indices (= value references) of the variables the kind's code reads. */
typedef struct {
    int J[3], x0[6], internal_step, cos_theta_min, kernel, interpolation, feedback;
    int observer_torque;                 /* ASTFTSMC's String parameter */
    int plant_inputs[9];                 /* u_*, d1_*, d2_* */
    int inputs[N_CONTROLLER_INPUTS];     /* phi .. dpsi, phi_ref .. ddpsi_ref */
    int gains[ASTFTSMC_MAX_PARAMETERS], start_gains[3];
    int rho1, eps;                       /* positions in the gains, or -1 */
    int profile[6][ASTF_PROFILE_SIZE];   /* 8 fields, seed, n, t1, A1, .. t4, A4 */
    int harmonic[12];
    /* Multirotor: its flat parameters (NM_MODEL.gains names them), start state
     * x0 .. rotor_speed0_4, inputs rotor_speed_cmd_* .. d2_* */
    int mr_params[ASTF_MULTIROTOR_PARAMETERS], mr_x0[16], mr_inputs[10];
    /* Mixer, PositionLoop, Trajectory: the variables vehicle_models.c reads */
    int vx[NM_VEHICLE_INDEX];
} nm_index;

typedef struct {
    char *name;
    fmi2CallbackFunctions callbacks;
    int logging_on;
    int categories;
    char message[MESSAGE_SIZE];
    const char *string_result[NM_MAX_VARIABLES];
    nm_index ix;
    nm_data d;
} nm_instance;

/* The parameter checks' tally: each reason is logged at error level as it is found
 * (DeclaredSlave.refuse), the host then gets fmi2Error. */
typedef struct {
    nm_instance *c;
    int count;
} problems;

/* fmi2_model.c, for vehicle_models.c */
int nm_find(const char *name);                               /* value reference or -1 */
void nm_problem(problems *p, const char *fmt, ...);
const char *nm_string_of(const nm_instance *c, int i);       /* a String's value */
void nm_check_kernel(problems *p, nm_instance *c);
int nm_apply_preset(problems *p, nm_instance *c);            /* 0: no such vehicle */

/* vehicle_models.c: the Mixer, PositionLoop and Trajectory kinds */
int nm_vehicle_index(nm_instance *c);                        /* 0: every name found */
void nm_vehicle_check(problems *p, nm_instance *c);          /* the twin's refusals */
void nm_vehicle_start(nm_instance *c);                       /* when initialization ends */
void nm_vehicle_outputs(nm_instance *c, double *out);
void nm_vehicle_step(nm_instance *c, double t, double h);

#endif
