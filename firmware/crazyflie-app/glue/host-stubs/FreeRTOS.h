#pragma once
#include <stdint.h>
typedef uint32_t TickType_t;
typedef uint32_t StackType_t;
typedef uint32_t UBaseType_t;
typedef void *TaskHandle_t;
#define M2T(X) ((unsigned int)(X))
#define T2M(X) ((unsigned int)(X))
