/* MujocoCabinRobot: the C twin of component.py, on MuJoCo's C library. It writes the MJCF
 * of mjcf.py (write_mjcf, the same text for the same parameters), compiles it, settles the
 * arm and steps it exactly as component.py does; see README.md. No FMI code. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "model.h"
#include "noise.h"
#include "py_check.h"
#include "MujocoCabinRobot_ports.h"

/* state: set-points s (6, m), saturated, MuJoCo's state (STATE_SIG) padded to MJ_STATE_MAX */
enum { X_S = 0, X_SATURATED = X_S + N_q0, X_MJ = X_SATURATED + 1, X_N = X_MJ + MJ_STATE_MAX };
const size_t MODEL_N_STATE = X_N;

/* STATIONS, DISCS_MAX, MJ_STATE_MAX and the SETTLE_ constants come from component.py
 * through the ports header */
#define STATE_SIG (mjSTATE_FULLPHYSICS | mjSTATE_WARMSTART | mjSTATE_CTRL)
#define DEG (M_PI / 180.0)

static const double BELLOW_DEG[3] = {90.0, 210.0, 330.0};

/* The per-instance MuJoCo objects, built once per parameter set. */
typedef struct {
    mjModel *model;
    mjData *data;
    double key[N_VARS];       /* the parameter values the model was built from */
    int key_i[N_VARS];
    char *key_base;
    int n_state;              /* mj_stateSize(model, STATE_SIG) */
    double settled[MJ_STATE_MAX];
    double loaded[MJ_STATE_MAX]; /* the state `data` holds, position and velocity stages done */
    int has_loaded;
    int tip, base;            /* site and body ids */
    int *disc;                /* body id of disc k of section s: disc[(s - 1) * n + k - 1] */
    int *site;                /* site id of bellow j's site on station k of section s */
} Sim;

/* --- the MJCF text (mjcf.py, line for line) ------------------------------------------ */
typedef struct { char *p; size_t n, cap; int failed; } Text;

static void put(Text *t, const char *fmt, ...) {
    va_list ap;
    for (;;) {
        size_t room = t->cap - t->n;
        va_start(ap, fmt);
        int len = vsnprintf(t->p ? t->p + t->n : NULL, t->p ? room : 0, fmt, ap);
        va_end(ap);
        if (len < 0) { t->failed = 1; return; }
        if (t->p && (size_t)len < room) { t->n += (size_t)len; return; }
        size_t cap = t->cap ? t->cap * 2 : 16384;
        while (cap < t->n + (size_t)len + 1) cap *= 2;
        char *p = realloc(t->p, cap);
        if (!p) { t->failed = 1; return; }
        t->p = p;
        t->cap = cap;
    }
}

/* up to 3 numbers as repr() gives them, space separated (mjcf._vec) */
static const char *vec(char out[3 * PY_REPR_LEN + 4], int n, double a, double b, double c) {
    char r[PY_REPR_LEN];
    double v[3] = {a, b, c};
    out[0] = '\0';
    for (int k = 0; k < n; k++) {
        if (k) strcat(out, " ");
        strcat(out, py_repr(v[k], r));
    }
    return out;
}

static void site_name(char out[32], int section, int bellow, int disc) {
    snprintf(out, 32, "b%d%d_%d", section, bellow, disc);
}

static char *write_mjcf(const ModelInstance *m) {
    const double *r = m->r;
    int n = m->i[VR_discs];
    double d = r[VR_d], rad = r[VR_disc_radius], m0 = r[VR_m0];
    double lengths[2] = {r[VR_L1], r[VR_L2]}, masses[2] = {r[VR_m1], r[VR_m2]};
    double sx = r[VR_base_size], sy = r[VR_base_size + 1], sz = r[VR_base_size + 2];
    const double *b0 = r + VR_b0;
    const char *base = m->s[VR_base];
    char v1[3 * PY_REPR_LEN + 4], v2[3 * PY_REPR_LEN + 4], nm[32];
    double ang[3];
    for (int j = 0; j < 3; j++) ang[j] = BELLOW_DEG[j] * DEG;
    Text t = {0};
    put(&t, "<mujoco model=\"MujocoCabinRobot\">\n");
    put(&t, "  <option timestep=\"%s\" gravity=\"0 0 0\" integrator=\"implicitfast\">\n",
        vec(v1, 1, r[VR_timestep], 0, 0));
    put(&t, "    <flag contact=\"disable\"/>\n");
    put(&t, "  </option>\n");
    put(&t, "  <worldbody>\n");
    put(&t, "    <body name=\"base\" pos=\"0 0 0\">\n");
    if (strcmp(base, "free") == 0) {
        put(&t, "      <freejoint name=\"base\"/>\n");
    } else if (strcmp(base, "translation") == 0) {
        put(&t, "      <joint name=\"base_x\" type=\"slide\" axis=\"1 0 0\"/>\n");
        put(&t, "      <joint name=\"base_y\" type=\"slide\" axis=\"0 1 0\"/>\n");
        put(&t, "      <joint name=\"base_z\" type=\"slide\" axis=\"0 0 1\"/>\n");
    }
    put(&t, "      <inertial pos=\"0 0 0\" mass=\"%s\" diaginertia=\"%s\"/>\n",
        vec(v1, 1, m0, 0, 0),
        vec(v2, 3, m0 * (sy * sy + sz * sz) / 3, m0 * (sx * sx + sz * sz) / 3,
            m0 * (sx * sx + sy * sy) / 3));
    put(&t, "      <geom name=\"base\" type=\"box\" size=\"%s\" mass=\"0\" "
        "rgba=\"0.6 0.6 0.65 1\"/>\n", vec(v1, 3, sx, sy, sz));
    for (int j = 0; j < 3; j++) {
        double x = d * cos(ang[j]), y = d * sin(ang[j]);
        site_name(nm, 1, j + 1, 0);
        put(&t, "      <site name=\"%s\" pos=\"%s\" size=\"0.004\"/>\n", nm,
            vec(v1, 3, b0[0] + x, b0[1] + y, b0[2]));
    }
    int depth = 3;  /* indent in units of two spaces */
    int closes = 0;
    for (int sec = 1; sec <= 2; sec++) {
        double seg = lengths[sec - 1] / n, m_disc = masses[sec - 1] / n;
        double i_rad = m_disc * rad * rad / 4, i_ax = m_disc * rad * rad / 2;
        double k_ax = n * r[VR_k_axial], c_ax = n * r[VR_c_axial];
        double k_b = n * r[VR_k_bend], c_b = n * r[VR_c_bend];
        for (int k = 1; k <= n; k++) {
            int first = sec == 1 && k == 1;
            put(&t, "%*s<body name=\"s%dd%d\" pos=\"%s\">\n", 2 * depth, "", sec, k,
                first ? vec(v1, 3, b0[0], b0[1], b0[2] + seg) : vec(v1, 3, 0.0, 0.0, seg));
            depth++;
            closes++;
            put(&t, "%*s<joint name=\"s%dd%d_slide\" type=\"slide\" axis=\"0 0 1\" "
                "stiffness=\"%s\" damping=\"%s\"/>\n", 2 * depth, "", sec, k,
                vec(v1, 1, k_ax, 0, 0), vec(v2, 1, c_ax, 0, 0));
            char half[3 * PY_REPR_LEN + 4];
            put(&t, "%*s<joint name=\"s%dd%d_ball\" type=\"ball\" pos=\"0 0 %s\" "
                "stiffness=\"%s\" damping=\"%s\"/>\n", 2 * depth, "", sec, k,
                vec(half, 1, -seg / 2, 0, 0), vec(v1, 1, k_b, 0, 0), vec(v2, 1, c_b, 0, 0));
            put(&t, "%*s<inertial pos=\"0 0 %s\" mass=\"%s\" diaginertia=\"%s\"/>\n",
                2 * depth, "", half, vec(v1, 1, m_disc, 0, 0), vec(v2, 3, i_rad, i_rad, i_ax));
            put(&t, "%*s<geom type=\"cylinder\" size=\"%s\" mass=\"0\" "
                "rgba=\"0.85 0.55 0.2 1\"/>\n", 2 * depth, "", vec(v1, 2, rad, 0.002, 0));
            for (int j = 0; j < 3; j++) {
                site_name(nm, sec, j + 1, k);
                put(&t, "%*s<site name=\"%s\" pos=\"%s\" size=\"0.004\"/>\n", 2 * depth, "",
                    nm, vec(v1, 3, d * cos(ang[j]), d * sin(ang[j]), 0.0));
            }
            if (sec == 2 && k == n)
                put(&t, "%*s<site name=\"tip\" pos=\"0 0 0\" size=\"0.006\"/>\n", 2 * depth, "");
        }
    }
    for (int c = 0; c < closes; c++) {
        depth--;
        put(&t, "%*s</body>\n", 2 * depth, "");
    }
    put(&t, "    </body>\n");
    put(&t, "  </worldbody>\n");
    put(&t, "  <tendon>\n");
    for (int sec = 1; sec <= 2; sec++) {
        for (int j = 1; j <= 3; j++) {
            put(&t, "    <spatial name=\"q%d%d\" width=\"0.003\">\n", sec, j);
            for (int k = 0; k <= n; k++) {
                /* section 2's bellows start on section 1's last disc */
                if (sec == 2 && k == 0) site_name(nm, 1, j, n);
                else site_name(nm, sec, j, k);
                put(&t, "      <site site=\"%s\"/>\n", nm);
            }
            put(&t, "    </spatial>\n");
        }
    }
    put(&t, "  </tendon>\n");
    put(&t, "  <actuator>\n");
    char range[3 * PY_REPR_LEN + 4];
    vec(range, 2, r[VR_q_min], r[VR_q_max], 0);
    for (int sec = 1; sec <= 2; sec++)
        for (int j = 1; j <= 3; j++)
            put(&t, "    <position name=\"q%d%d\" tendon=\"q%d%d\" kp=\"%s\" kv=\"%s\" "
                "ctrlrange=\"%s\"/>\n", sec, j, sec, j, vec(v1, 1, r[VR_kp], 0, 0),
                vec(v2, 1, r[VR_kv], 0, 0), range);
    put(&t, "  </actuator>\n");
    put(&t, "</mujoco>\n");
    if (t.failed) {
        free(t.p);
        return NULL;
    }
    return t.p;
}


static Sim *simulation(ModelInstance *m);

/* The MuJoCo model the parameters give (compiled and settled here, once per parameter
 * set, so that a model MuJoCo refuses is reported as a parameter problem); the plumbing
 * runs it only after the declared ranges hold (ports_check). */
int model_check(ModelInstance *m) { return simulation(m) ? 0 : 1; }

/* --- the simulation ------------------------------------------------------------------ */
static void sim_free(Sim *sim) {
    if (!sim) return;
    if (sim->data) mj_deleteData(sim->data);
    if (sim->model) mj_deleteModel(sim->model);
    free(sim->key_base);
    free(sim->disc);
    free(sim->site);
    free(sim);
}

static void release(ModelInstance *m) {
    sim_free((Sim *)m->data);
    m->data = NULL;
}

/* every parameter value except the noise's (component.py, MujocoCabinRobot._key) */
static int is_key(int vr) {
    return VAR_KIND[vr] == 2 && !(vr >= VR_sigma_Pa && vr < VR_sigma_Pa + N_sigma_Pa) &&
           vr != VR_seed && vr != VR_base;
}

static int same_parameters(const Sim *sim, const ModelInstance *m) {
    for (int vr = 0; vr < N_VARS; vr++)
        if (is_key(vr) && (memcmp(&sim->key[vr], &m->r[vr], sizeof(double)) ||
                           sim->key_i[vr] != m->i[vr]))
            return 0;
    return strcmp(sim->key_base, m->s[VR_base]) == 0;
}

static double max_abs(const double *v, int n) {
    double worst = 0.0;
    for (int k = 0; k < n; k++) {
        double a = fabs(v[k]);
        if (!(a <= worst)) worst = a;  /* NaN wins, as np.max does */
    }
    return worst;
}

/* The initial equilibrium at set-points q0 (component.py, MujocoCabinRobot._settle). */
static void settle(Sim *sim, const ModelInstance *m) {
    mjModel *model = sim->model;
    mjData *data = sim->data;
    const char *base = m->s[VR_base];
    int n_base = strcmp(base, "welded") == 0 ? 0 : (strcmp(base, "free") == 0 ? 6 : 3);
    int nv = model->nv, nu = model->nu;
    double *damping = malloc(sizeof(double) * (size_t)nv);
    double *kv = malloc(sizeof(double) * (size_t)nu);
    for (int k = 0; k < nv; k++) damping[k] = model->dof_damping[k];
    for (int k = 0; k < nu; k++) kv[k] = model->actuator_biasprm[k * mjNBIAS + 2];
    for (int k = 0; k < nv; k++) model->dof_damping[k] = damping[k] * SETTLE_DAMPING;
    for (int k = 0; k < n_base; k++) model->dof_damping[k] = SETTLE_BASE_DAMPING;
    for (int k = 0; k < nu; k++) model->actuator_biasprm[k * mjNBIAS + 2] = kv[k] * SETTLE_DAMPING;
    const double *q0 = m->r + VR_q0;
    double lo = m->r[VR_q_min], hi = m->r[VR_q_max], error[N_q0];
    for (int k = 0; k < nu; k++) data->ctrl[k] = q0[k];
    for (int step = 0; step < SETTLE_STEPS_MAX; step++) {
        mj_step(model, data);
        /* integral action on the set-points until the bellows measure q0 */
        for (int k = 0; k < nu; k++) {
            error[k] = q0[k] - data->ten_length[k];
            double v = data->ctrl[k] + SETTLE_GAIN * error[k];
            v = v < lo ? lo : v;  /* np.maximum then np.minimum (NaN stays NaN) */
            v = v > hi ? hi : v;
            data->ctrl[k] = v;
        }
        if (max_abs(data->qvel, nv) < SETTLE_QVEL && max_abs(error, nu) < SETTLE_Q) break;
    }
    for (int k = 0; k < nv; k++) model->dof_damping[k] = damping[k];
    for (int k = 0; k < nu; k++) model->actuator_biasprm[k * mjNBIAS + 2] = kv[k];
    free(damping);
    free(kv);
    for (int k = 0; k < nv; k++) data->qvel[k] = 0.0;
    for (int k = 0; k < nv; k++) data->qacc_warmstart[k] = 0.0;
    data->time = 0.0;
    if (n_base) {
        mj_kinematics(model, data);
        mj_comPos(model, data);
        double cm[3] = {data->subtree_com[0], data->subtree_com[1], data->subtree_com[2]};
        for (int k = 0; k < 3; k++) data->qpos[k] -= cm[k];
    }
    memset(sim->settled, 0, sizeof sim->settled);
    mj_getState(model, data, sim->settled, STATE_SIG);
}

static int body_id(const mjModel *model, const char *fmt, int a, int b) {
    char name[32];
    snprintf(name, sizeof name, fmt, a, b);
    return mj_name2id(model, mjOBJ_BODY, name);
}

/* Compile the MJCF of the parameters and settle it; NULL after m->error on failure. */
static Sim *sim_build(ModelInstance *m) {
    char error[1024] = "";
    Sim *sim = calloc(1, sizeof *sim);
    char *xml = write_mjcf(m);
    if (!sim || !xml) {
        m->error(m, "MuJoCo model: out of memory");
        free(xml);
        sim_free(sim);
        return NULL;
    }
    mjSpec *spec = mj_parseXMLString(xml, NULL, error, sizeof error);
    free(xml);
    if (spec) {
        sim->model = mj_compile(spec, NULL);
        if (!sim->model) snprintf(error, sizeof error, "%s", mjs_getError(spec));
        mj_deleteSpec(spec);
    }
    if (sim->model) sim->data = mj_makeData(sim->model);
    int n = m->i[VR_discs];
    sim->disc = calloc((size_t)(2 * n), sizeof(int));
    sim->site = calloc((size_t)(2 * 3 * (n + 1)), sizeof(int));
    if (!sim->model || !sim->data || !sim->disc || !sim->site) {
        m->error(m, "MuJoCo model: %s", error[0] ? error : "out of memory");
        sim_free(sim);
        return NULL;
    }
    sim->n_state = mj_stateSize(sim->model, STATE_SIG);
    if (sim->n_state > MJ_STATE_MAX) {
        m->error(m, "MuJoCo model: its state needs %d doubles, more than the %d an FMU state "
                 "holds", sim->n_state, MJ_STATE_MAX);
        sim_free(sim);
        return NULL;
    }
    sim->tip = mj_name2id(sim->model, mjOBJ_SITE, "tip");
    sim->base = mj_name2id(sim->model, mjOBJ_BODY, "base");
    for (int sec = 1; sec <= 2; sec++) {
        for (int k = 1; k <= n; k++) sim->disc[(sec - 1) * n + k - 1] = body_id(sim->model, "s%dd%d", sec, k);
        for (int j = 1; j <= 3; j++)
            for (int k = 0; k <= n; k++) {
                char nm[32];
                if (k == 0) site_name(nm, 1, j, sec == 1 ? 0 : n);
                else site_name(nm, sec, j, k);
                sim->site[((sec - 1) * 3 + j - 1) * (n + 1) + k] =
                    mj_name2id(sim->model, mjOBJ_SITE, nm);
            }
    }
    memcpy(sim->key, m->r, sizeof sim->key);
    memcpy(sim->key_i, m->i, sizeof sim->key_i);
    sim->key_base = malloc(strlen(m->s[VR_base]) + 1);
    if (!sim->key_base) {
        m->error(m, "MuJoCo model: out of memory");
        sim_free(sim);
        return NULL;
    }
    strcpy(sim->key_base, m->s[VR_base]);
    settle(sim, m);
    return sim;
}

/* The simulation of the current parameters, built when they changed. */
static Sim *simulation(ModelInstance *m) {
    Sim *sim = (Sim *)m->data;
    if (sim && same_parameters(sim, m)) return sim;
    release(m);
    m->release = release;
    m->data = sim_build(m);
    return (Sim *)m->data;
}

/* Make the MjData hold the state in m->x, position and velocity stages current. */
static void load(Sim *sim, const ModelInstance *m) {
    const double *mj = m->x + X_MJ;
    if (sim->has_loaded && memcmp(sim->loaded, mj, sizeof(double) * (size_t)sim->n_state) == 0)
        return;
    mj_setState(sim->model, sim->data, mj, STATE_SIG);
    mj_step1(sim->model, sim->data);
    memcpy(sim->loaded, mj, sizeof(double) * (size_t)sim->n_state);
    sim->has_loaded = 1;
}

void model_init(ModelInstance *m) {
    double *x = m->x;
    memset(x, 0, sizeof(double) * X_N);
    for (int k = 0; k < N_q0; k++) x[X_S + k] = m->r[VR_q0 + k];
    Sim *sim = simulation(m);  /* built by model_check */
    if (!sim) return;
    memcpy(x + X_MJ, sim->settled, sizeof(double) * MJ_STATE_MAX);
    /* the set-points that hold q0: ctrl, the last part of the MuJoCo state */
    for (int k = 0; k < N_q0; k++) x[X_S + k] = sim->settled[sim->n_state - N_q0 + k];
}

/* STATIONS points along the chain pts[0..n] (3 each), linear in the disc index. */
static void resample(const double *const *pts, int n, double *out) {
    for (int i = 0; i < STATIONS; i++) {
        double frac = (double)(i * n) / (STATIONS - 1);
        int lo = (int)floor(frac);
        if (lo > n - 1) lo = n - 1;
        double w = frac - lo;
        for (int c = 0; c < 3; c++) out[3 * i + c] = pts[lo][c] * (1 - w) + pts[lo + 1][c] * w;
    }
}

void model_outputs(ModelInstance *m) {
    Sim *sim = simulation(m);
    if (!sim) return;
    load(sim, m);
    const mjModel *model = sim->model;
    const mjData *data = sim->data;
    double *r = m->r;
    const double *tp = data->site_xpos + 3 * sim->tip, *R = data->site_xmat + 9 * sim->tip;
    double nx = R[2], ny = R[5], nz = R[8];
    double pa[5] = {tp[0], tp[1], tp[2], atan2(ny, nx), atan2(nz, hypot(nx, ny))};
    int noisy = 0;
    for (int j = 0; j < N_sigma_Pa; j++) noisy |= r[VR_sigma_Pa + j] > 0;
    for (int j = 0; j < 5; j++) {
        r[VR_Pa_true + j] = pa[j];
        r[VR_Pa + j] = noisy ? pa[j] + r[VR_sigma_Pa + j] *
                                   noise_gauss((uint64_t)m->i[VR_seed], m->step, (uint64_t)j)
                             : pa[j];
    }
    double vel[6];
    mj_objectVelocity(model, data, mjOBJ_SITE, sim->tip, vel, 0);
    for (int k = 0; k < 3; k++) {
        r[VR_w_tip + k] = vel[k];
        r[VR_v_tip + k] = vel[3 + k];
        r[VR_r0 + k] = data->xpos[3 * sim->base + k];
        r[VR_cm + k] = data->subtree_com[k];
    }
    for (int k = 0; k < 4; k++) r[VR_base_quat + k] = data->xquat[4 * sim->base + k];
    for (int k = 0; k < N_q; k++) {
        double q = data->ten_length[k];
        r[VR_q + k] = q;
        r[VR_q_set + k] = m->x[X_S + k];
        r[VR_bellow_force + k] = r[VR_kp] * (m->x[X_S + k] - q) - r[VR_kv] * data->ten_velocity[k];
    }
    r[VR_saturated] = m->x[X_SATURATED];
    /* the stations: disc centres from the arm root (b0 on the base), then each bellow */
    int n = m->i[VR_discs];
    double root[3], rb[3];
    mju_mulMatVec(rb, data->xmat + 9 * sim->base, r + VR_b0, 3, 3);
    for (int k = 0; k < 3; k++) root[k] = data->xpos[3 * sim->base + k] + rb[k];
    const double *pts[DISCS_MAX + 1];
    for (int sec = 1; sec <= 2; sec++) {
        pts[0] = sec == 1 ? root : data->xpos + 3 * sim->disc[n - 1];
        for (int k = 1; k <= n; k++) pts[k] = data->xpos + 3 * sim->disc[(sec - 1) * n + k - 1];
        resample(pts, n, r + VR_backbone + (sec - 1) * 3 * STATIONS);
        for (int j = 0; j < 3; j++) {
            for (int k = 0; k <= n; k++)
                pts[k] = data->site_xpos + 3 * sim->site[((sec - 1) * 3 + j) * (n + 1) + k];
            resample(pts, n, r + VR_bellow_lines + ((sec - 1) * 3 + j) * 3 * STATIONS);
        }
    }
}

int model_advance(ModelInstance *m, double h) {
    Sim *sim = simulation(m);
    if (!sim) return 1;
    load(sim, m);
    mjModel *model = sim->model;
    mjData *data = sim->data;
    double dt = m->r[VR_timestep], lo = m->r[VR_q_min], hi = m->r[VR_q_max];
    int n_sub = (int)llround(h / dt);
    if (n_sub < 1 || fabs(n_sub * dt - h) > 1e-9 * h) {
        char hs[PY_REPR_LEN], dts[PY_REPR_LEN];
        m->error(m, "the step h = %s s is not a whole number of timestep = %s s",
                 py_repr(h, hs), py_repr(dt, dts));
        return 1;
    }
    double *s = m->x + X_S;
    const double *qdot = m->r + VR_qdot;
    int hit = 0;
    for (int sub = 0; sub < n_sub; sub++) {
        for (int k = 0; k < N_q0; k++) {
            double free_ = s[k] + dt * qdot[k];
            double v = free_ < lo ? lo : free_;  /* np.maximum/np.minimum: NaN stays NaN */
            v = v > hi ? hi : v;
            hit |= v != free_;
            s[k] = v;
            data->ctrl[k] = v;
        }
        mj_step2(model, data);
        mj_step1(model, data);
    }
    if (data->warning[mjWARN_BADQACC].number) {
        char ts[PY_REPR_LEN];
        m->error(m, "MuJoCo diverged (bad qacc) in the step from t = %s s", py_repr(m->t, ts));
        return 1;
    }
    m->x[X_SATURATED] = hit;
    mj_getState(model, data, m->x + X_MJ, STATE_SIG);
    memcpy(sim->loaded, m->x + X_MJ, sizeof(double) * (size_t)sim->n_state);
    return 0;
}
