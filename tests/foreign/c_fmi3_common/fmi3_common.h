/* What a model of the FMI 3 test FMUs needs before its struct Model (fmi3_common.c). */
#ifndef FMI3_COMMON_H
#define FMI3_COMMON_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define BIN_MAX 32
typedef struct { size_t size; unsigned char data[BIN_MAX]; } Bin; /* a Binary value */
#endif
