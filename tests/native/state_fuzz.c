/* Exercise a native FMU's state and error paths under the sanitizers (tests only).
 *
 *   state_fuzz <binary> <guid> <vr of the String parameter "kind">
 *
 * Steps the Disturbance with gaussian noise, takes and reuses FMU states, then feeds
 * fmi2DeSerializeFMUstate 20000 truncated, extended or bit-flipped copies of a valid
 * state (applying those it accepts), bad buffers and bad value references, resets and
 * frees. Built with -fsanitize=address,undefined, any memory error aborts it; it prints
 * how many damaged states were refused.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdarg.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) { (void)e;(void)n;(void)s;(void)c;(void)m; }
#define L(T,n) T *n = (T*)dlsym(lib, #n)
int main(int argc, char **argv) {
  if (argc < 4) return 2;
  void *lib = dlopen(argv[1], RTLD_NOW); const char *guid = argv[2];
  if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  L(fmi2InstantiateTYPE, fmi2Instantiate); L(fmi2SetupExperimentTYPE, fmi2SetupExperiment);
  L(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode); L(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode);
  L(fmi2DoStepTYPE, fmi2DoStep); L(fmi2GetRealTYPE, fmi2GetReal); L(fmi2SetStringTYPE, fmi2SetString); L(fmi2GetStringTYPE, fmi2GetString);
  L(fmi2GetFMUstateTYPE, fmi2GetFMUstate); L(fmi2SetFMUstateTYPE, fmi2SetFMUstate); L(fmi2FreeFMUstateTYPE, fmi2FreeFMUstate);
  L(fmi2SerializedFMUstateSizeTYPE, fmi2SerializedFMUstateSize); L(fmi2SerializeFMUstateTYPE, fmi2SerializeFMUstate);
  L(fmi2DeSerializeFMUstateTYPE, fmi2DeSerializeFMUstate); L(fmi2ResetTYPE, fmi2Reset); L(fmi2FreeInstanceTYPE, fmi2FreeInstance);
  L(fmi2SetRealTYPE, fmi2SetReal);
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c = fmi2Instantiate("a", fmi2CoSimulation, guid, "", &cb, 0, 0);
  if (!c) return 1;
  fmi2SetupExperiment(c, 0, 0, 0, 0, 0); fmi2EnterInitializationMode(c);
  fmi2ValueReference vk = (fmi2ValueReference)atoi(argv[3]); const char *g = "gaussian"; fmi2SetString(c, &vk, 1, &g);
  fmi2ValueReference zv[5] = {0,1,2,3,4}; double z[5];
  fmi2GetReal(c, zv, 5, z);
  fmi2ExitInitializationMode(c);
  fmi2FMUstate st = NULL;
  for (int k = 0; k < 100; k++) { fmi2GetReal(c, zv, 5, z); fmi2DoStep(c, k*1e-3, 1e-3, 0); if (k==50) fmi2GetFMUstate(c, &st); }
  fmi2GetFMUstate(c, &st); /* reuse */
  size_t n; fmi2SerializedFMUstateSize(c, st, &n); char *buf = malloc(n); fmi2SerializeFMUstate(c, st, buf, n);
  fmi2SerializeFMUstate(c, st, buf, n - 1); /* too small */
  int refused = 0;
  srand(1);
  for (int trial = 0; trial < 20000; trial++) {
    size_t m = (size_t)(rand() % (int)(n + 16)); char *b = malloc(m ? m : 1);
    memcpy(b, buf, m < n ? m : n); if (m) b[rand() % m] ^= (char)(1 << (rand() % 8));
    fmi2FMUstate s2 = NULL;
    if (fmi2DeSerializeFMUstate(c, b, m, &s2) == fmi2OK) { fmi2SetFMUstate(c, s2); fmi2FreeFMUstate(c, &s2); } else refused++;
    free(b);
  }
  fmi2FMUstate s3 = NULL; fmi2DeSerializeFMUstate(c, buf, n, &s3); fmi2SetFMUstate(c, s3); fmi2FreeFMUstate(c, &s3);
  fmi2DeSerializeFMUstate(c, NULL, 0, &s3);
  fmi2SetFMUstate(c, st); fmi2FreeFMUstate(c, &st);
  const char *out; fmi2GetString(c, &vk, 1, &out);
  fmi2ValueReference bad = 999; double v = 1; fmi2SetReal(c, &bad, 1, &v); fmi2SetReal(c, zv, 1, &v);
  fmi2Reset(c); fmi2FreeInstance(c); free(buf);
  printf("refused %d of 20000\n", refused);
  return 0;
}
