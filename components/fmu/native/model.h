/* The contract between the shared FMI plumbing (fmi2_slave.c and fmi3_slave.c, both on
 * slave_core.h) and one model's C file: the same model file builds as FMI 2.0 and 3.0.
 *
 * A model file (components/<model>/<FmuName>.c) includes this header and its generated
 * ports header (<FmuName>_ports.h: value references, sizes, start values, all from the
 * Python port declaration). It defines MODEL_N_STATE and the four functions below; it
 * contains no FMI code. Variables live in three arrays indexed by value reference (one value reference per
 * flat element, declaration order, vectors flattened, as components.contract.Component.layout).
 * Units are those of the port declaration (SI: m, rad, s).
 *
 * What the plumbing guarantees a model file (in both FMI versions):
 * - model_check runs at exitInitializationMode, and before outputs are read in
 *   initialization mode (then model_init too); model_init and model_outputs only run
 *   after a successful model_check.
 * - m->step is 0 after initialization and counts DoStep calls (restored with the FMU
 *   state); use it with noise.h: noise_gauss(seed, m->step, index).
 * - m->t is the communication point; after a step it is currentCommunicationPoint + h.
 * - Local headers a model includes ("x.h" or "../other_model/x.h") are found beside the
 *   including file or in components/fmu/native/, and ship flattened in the FMU's sources/.
 */
#ifndef ZNN_MODEL_H
#define ZNN_MODEL_H

#include <stddef.h>

typedef struct ModelInstance ModelInstance;

struct ModelInstance {
    double t;            /* s: the current communication point */
    double *r;           /* Real values by value reference (N_VARS long; unused slots 0) */
    int *i;              /* Integer and Boolean values by value reference */
    const char **s;      /* String values by value reference (owned by the plumbing) */
    double *x;           /* the model's explicit state: MODEL_N_STATE doubles */
    unsigned long long step;  /* communication steps taken so far (the noise counter) */
    /* log an error with its reason (always reaches the FMI logger, debug logging or not) */
    void (*error)(ModelInstance *m, const char *fmt, ...);
    void *plumbing;      /* private to the plumbing */
    /* a model sets it in model_advance to end the simulation after that (completed) step:
     * FMI 3 reports terminateSimulation, FMI 2 fmi2Discard and fmi2Terminated */
    int terminate;
    /* A model that owns more than its state (e.g. a physics engine's objects) keeps it here,
     * and sets `release` to free it; the plumbing calls release at FreeInstance. Both
     * start NULL, and the FMU state never holds them (it holds x). */
    void *data;
    void (*release)(ModelInstance *m);
};

/* Defined by each model file. */
extern const size_t MODEL_N_STATE;   /* doubles of explicit state */

/* Check the parameters (at exitInitializationMode). Calls m->error once per problem, naming
 * the parameter and its allowed range; returns the number of problems (0: valid). */
int model_check(ModelInstance *m);

/* The initial state m->x from the parameters (after a successful model_check). */
void model_init(ModelInstance *m);

/* Every output at m->t from the inputs, parameters and state (direct feedthrough: the
 * plumbing calls it lazily after inputs changed, before an output is read). */
void model_outputs(ModelInstance *m);

/* The state at m->t + h with the inputs held over [t, t + h]; the plumbing then advances
 * m->t and m->step. Returns 0, or nonzero after calling m->error with the reason. */
int model_advance(ModelInstance *m, double h);

#endif
