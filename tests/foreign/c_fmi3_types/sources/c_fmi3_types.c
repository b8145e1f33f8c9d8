/* CFmi3Types: an FMI 3.0 co-simulation test FMU with one input and one output of every
 * FMI 3 type but Binary and Clock (Float32, Float64, Int8..UInt64, Boolean, String).
 *
 * k counts the doSteps. Each output is its input plus k, in its own type's arithmetic
 * (integers wrap; Float32 adds k * 0.25f in float), Boolean y = u xor (k odd), String
 * y = "<u>#<k>", Binary y = each byte of u plus k (mod 256). Parameter stop_after (UInt32, 0: never): the doStep that makes
 * k == stop_after sets terminateSimulation. Parameter early_return (Boolean): every doStep
 * claims an early return, which a master that did not allow it must refuse.
 */
#include "fmi3_common.h"

#define INSTANTIATION_TOKEN "{6a1f3e2c-3b51-4f9a-9e0d-f3f3f3f30001}"

typedef struct {
    float u_f32, y_f32;
    double u_f64, y_f64;
    int8_t u_i8, y_i8;
    uint8_t u_u8, y_u8;
    int16_t u_i16, y_i16;
    uint16_t u_u16, y_u16;
    int32_t u_i32, y_i32;
    uint32_t u_u32, y_u32;
    int64_t u_i64, y_i64;
    uint64_t u_u64, y_u64;
    bool u_b, y_b;
    char u_s[64], y_s[64];
    Bin u_bin, y_bin;
    uint32_t stop_after;
    bool early_return;
    uint64_t k;
} Model;

#include "fmi3_common.c"

#define IO(vr_in, T, fi, fo) {vr_in, T, offsetof(Model, fi), 1, -1, 1, 0}, \
                             {vr_in + 1, T, offsetof(Model, fo), 1, -1, 0, 0}
static const Var VARS[] = {
    IO(1, T_F32, u_f32, y_f32),   IO(3, T_F64, u_f64, y_f64), IO(5, T_I8, u_i8, y_i8),
    IO(7, T_U8, u_u8, y_u8),      IO(9, T_I16, u_i16, y_i16), IO(11, T_U16, u_u16, y_u16),
    IO(13, T_I32, u_i32, y_i32),  IO(15, T_U32, u_u32, y_u32), IO(17, T_I64, u_i64, y_i64),
    IO(19, T_U64, u_u64, y_u64),  IO(21, T_BOOL, u_b, y_b),    IO(23, T_STR, u_s, y_s),
    {25, T_U32, offsetof(Model, stop_after), 1, -1, 1, 0},
    {26, T_BOOL, offsetof(Model, early_return), 1, -1, 1, 0},
    IO(27, T_BIN, u_bin, y_bin),
};

static const Var *model_vars(size_t *n) {
    *n = sizeof VARS / sizeof VARS[0];
    return VARS;
}

static void model_reset(Model *m) {
    /* the start values of the modelDescription */
    *m = (Model){0};
    m->u_f32 = 0.5f; m->u_f64 = 1.5; m->u_i8 = 120; m->u_u8 = 250; m->u_i16 = -32760;
    m->u_u16 = 65530; m->u_i32 = 2147483640; m->u_u32 = 4294967290u;
    m->u_i64 = -5000000000LL; m->u_u64 = 5000000000ULL; m->u_b = false;
    snprintf(m->u_s, sizeof m->u_s, "%s", "a");
    m->u_bin.size = 2; m->u_bin.data[0] = 0x01; m->u_bin.data[1] = 0xff;
}

static void model_outputs(Model *m) {
    uint64_t k = m->k;
    m->y_f32 = m->u_f32 + (float)k * 0.25f;
    m->y_f64 = m->u_f64 + (double)k;
    m->y_i8 = (int8_t)(uint8_t)((uint8_t)m->u_i8 + (uint8_t)k);
    m->y_u8 = (uint8_t)(m->u_u8 + k);
    m->y_i16 = (int16_t)(uint16_t)((uint16_t)m->u_i16 + (uint16_t)k);
    m->y_u16 = (uint16_t)(m->u_u16 + k);
    m->y_i32 = (int32_t)(uint32_t)((uint32_t)m->u_i32 + (uint32_t)k);
    m->y_u32 = (uint32_t)(m->u_u32 + k);
    m->y_i64 = (int64_t)((uint64_t)m->u_i64 + k);
    m->y_u64 = m->u_u64 + k;
    m->y_b = m->u_b != (k % 2 == 1);
    snprintf(m->y_s, sizeof m->y_s, "%.40s#%llu", m->u_s, (unsigned long long)k);
    m->y_bin.size = m->u_bin.size;
    for (size_t j = 0; j < m->u_bin.size; j++)
        m->y_bin.data[j] = (uint8_t)(m->u_bin.data[j] + k);
}

static int model_step(Instance *inst, double t, double h, bool *terminate) {
    (void)t; (void)h;
    Model *m = &inst->m;
    m->k++;
    *terminate = m->stop_after != 0 && m->k >= m->stop_after;
    return m->early_return ? 1 : 0;
}
