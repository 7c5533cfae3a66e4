#pragma once
#include <stdbool.h>
#include <stdint.h>
/* crazyflie-firmware src/modules/interface/commander.h */
#define COMMANDER_PRIORITY_DISABLE 0
#define COMMANDER_PRIORITY_LOWEST 1
#define COMMANDER_PRIORITY_HIGHLEVEL 1
#define COMMANDER_PRIORITY_CRTP 2
#define COMMANDER_PRIORITY_EXTRX 3
/* crazyflie-firmware src/modules/interface/stabilizer_types.h, the fields the glue sets */
typedef enum { modeDisable = 0, modeAbs, modeVelocity } stab_mode_t;
typedef struct { stab_mode_t x, y, z, roll, pitch, yaw, quat; } setpoint_mode_t;
typedef struct { uint32_t timestamp; float x, y, z; } point_t;
typedef point_t velocity_t;
typedef struct setpoint_s {
  uint32_t timestamp;
  float thrust;
  point_t position;
  velocity_t velocity;
  bool velocity_body;
  setpoint_mode_t mode;
} setpoint_t;
void commanderSetSetpoint(setpoint_t *setpoint, int priority);
void commanderRelaxPriority(void);
