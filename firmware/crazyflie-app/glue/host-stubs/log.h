#pragma once
#include <stdbool.h>
#include <stdint.h>
typedef uint16_t logVarId_t;
logVarId_t logGetVarId(const char *group, const char *name);
static inline bool logVarIdIsValid(logVarId_t varId) { return varId != 0xffffu; }
float logGetFloat(logVarId_t varid);
unsigned int logGetUint(logVarId_t varid);
/* The log table is the firmware's; on the host the counters are read
 * through dvg_app_stats. */
#define LOG_GROUP_START(NAME)
#define LOG_GROUP_STOP(NAME)
#define LOG_ADD(TYPE, NAME, ADDRESS)
