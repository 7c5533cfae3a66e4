/*
 * dvg app task: the firmware side of the app. Every loop it takes at most
 * one packet from the app channel (CRTP port 13, channel 2), hands it to
 * the Rust app (or ticks it), and does what the returned command says.
 * The decisions (frames, policy, hover/land) are the Rust app's
 * (src/flight.rs); this file only talks to the firmware:
 *
 * - setpoints go at COMMANDER_PRIORITY_CRTP, the priority of cfclient and
 *   cflib, below an RC receiver (EXTRX): the operator can always override;
 * - nothing is sent before the first good frame, so other controllers
 *   (cflib, the high-level commander) keep the drone until then;
 * - at the end of a landing the motors are cut with an empty setpoint and
 *   the commander's priority is relaxed, so any source takes over;
 * - a Rust panic lands the drone from here and parks the task on a delay,
 *   so the idle task keeps feeding the hardware watchdog.
 *
 * Counters are in the `dvg` log group; `dvg.resume` (param) lets a landed
 * app fly again. Protocol: docs/protocol.md. Agent index, speed and
 * height are set at build time (DVG_AGENT, DVG_SPEED, DVG_HEIGHT).
 */
#define DEBUG_MODULE "DVG"

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "app.h"
#include "app_channel.h"
#include "commander.h"
#include "debug.h"
#include "FreeRTOS.h"
#include "log.h"
#include "param.h"
#include "task.h"

#include "dvg_app.h"

#ifndef DVG_AGENT
#define DVG_AGENT 0
#endif
#ifndef DVG_SPEED
#define DVG_SPEED 0.3f
#endif
#ifndef DVG_HEIGHT
#define DVG_HEIGHT 0.5f
#endif
/* Longest wait for a packet; the loop runs at least this often. */
#define DVG_PERIOD_MS 10

static setpoint_t setpoint;
/* True while a setpoint of ours stands in the commander. */
static bool inControl;
/* The last height we commanded, where a panic landing starts. */
static float lastZ;
/* stateEstimate.{x, y, z, vx, vy, vz}, then lighthouse.bsActive. */
static logVarId_t estimateVars[6];
static logVarId_t lighthouseVar;

/* Published in the log group `dvg` below. */
static DvgStats stats;
static uint8_t phase;
static uint16_t node = 0xFFFF;
static uint32_t stackFree;
/* Set by the operator (param dvg.resume = 1) to fly again after a landing. */
static uint8_t resumeRequest;

static float logFloatOrNan(logVarId_t id)
{
  return logVarIdIsValid(id) ? logGetFloat(id) : NAN;
}

static float estimatedZ(void)
{
  return logFloatOrNan(estimateVars[2]);
}

/* The drone's own estimate, for its report (NaN where the estimator has no
 * such variable; 0 base stations without a Lighthouse deck). */
static DvgEstimate estimate(void)
{
  DvgEstimate e;
  e.x = logFloatOrNan(estimateVars[0]);
  e.y = logFloatOrNan(estimateVars[1]);
  e.z = logFloatOrNan(estimateVars[2]);
  e.vx = logFloatOrNan(estimateVars[3]);
  e.vy = logFloatOrNan(estimateVars[4]);
  e.vz = logFloatOrNan(estimateVars[5]);
  e.lighthouse = logVarIdIsValid(lighthouseVar) ? (uint16_t)logGetUint(lighthouseVar) : 0;
  return e;
}

static void fly(float vx, float vy, float z)
{
  memset(&setpoint, 0, sizeof(setpoint));
  setpoint.mode.x = modeVelocity;
  setpoint.mode.y = modeVelocity;
  setpoint.mode.z = modeAbs;
  setpoint.mode.yaw = modeVelocity;
  setpoint.velocity.x = vx;
  setpoint.velocity.y = vy;
  setpoint.position.z = z;
  setpoint.velocity_body = false;
  commanderSetSetpoint(&setpoint, COMMANDER_PRIORITY_CRTP);
  inControl = true;
  lastZ = z;
}

static void release(void)
{
  memset(&setpoint, 0, sizeof(setpoint)); /* all modes disabled: motors off */
  commanderSetSetpoint(&setpoint, COMMANDER_PRIORITY_CRTP);
  commanderRelaxPriority();
  inControl = false;
}

static void apply(const DvgCommand *c)
{
  switch (c->kind) {
  case DVG_FLY:
    fly(c->vx, c->vy, c->z);
    break;
  case DVG_RELEASE:
    release();
    break;
  default: /* DVG_IDLE: send nothing */
    break;
  }
}

int dvgGlueInit(void)
{
  static const char *const names[6] = { "x", "y", "z", "vx", "vy", "vz" };
  for (int i = 0; i < 6; i++) {
    estimateVars[i] = logGetVarId("stateEstimate", names[i]);
  }
  lighthouseVar = logGetVarId("lighthouse", "bsActive");
  int err = dvg_app_init(DVG_AGENT, DVG_SPEED, DVG_HEIGHT);
  if (err != 0) {
    DEBUG_PRINT("not started: error %d (-1 blob, -2 agent %d not in the team, -3 state too long, -4 speed/height)\n", err, DVG_AGENT);
  } else {
    DEBUG_PRINT("running, agent %d\n", DVG_AGENT);
  }
  return err;
}

void dvgGlueStep(void)
{
  uint8_t packet[APPCHANNEL_MTU];
  size_t n = appchannelReceiveDataPacket(packet, sizeof(packet), DVG_PERIOD_MS);
  uint32_t now = T2M(xTaskGetTickCount());
  if (appchannelHasOverflowOccurred()) {
    dvg_app_note_overflow();
  }
  if (resumeRequest) {
    resumeRequest = 0;
    dvg_app_resume();
  }
  DvgCommand c = n > 0 ? dvg_app_on_packet(packet, n, now, estimatedZ()) : dvg_app_tick(now);
  apply(&c);
  if (c.answered) {
    /* The signed report: own estimate, health, the node acted in. */
    DvgEstimate e = estimate();
    uint8_t report[APPCHANNEL_MTU];
    size_t len = dvg_app_report(&e, report, sizeof(report));
    if (len > 0) {
      appchannelSendDataPacket(report, len);
    }
  }
  stats = dvg_app_stats();
  phase = c.phase;
  node = c.node;
  stackFree = (uint32_t)uxTaskGetStackHighWaterMark(NULL) * sizeof(StackType_t);
}

/* Called by the Rust panic handler; never returns. */
void dvgGluePanic(void)
{
  DEBUG_PRINT("panic: landing\n");
  if (inControl) {
    float z0 = lastZ;
    uint32_t start = T2M(xTaskGetTickCount());
    while (1) {
      float z = dvg_emergency_descent(z0, T2M(xTaskGetTickCount()) - start);
      if (z < 0.0f) {
        break;
      }
      fly(0.0f, 0.0f, z);
      vTaskDelay(M2T(DVG_PERIOD_MS));
    }
    release();
  }
  while (1) {
    vTaskDelay(M2T(1000));
  }
}

void appMain(void)
{
  if (dvgGlueInit() != 0) {
    return; /* the firmware parks the app task */
  }
  while (1) {
    dvgGlueStep();
  }
}

LOG_GROUP_START(dvg)
LOG_ADD(LOG_UINT32, frames, &stats.frames)
LOG_ADD(LOG_UINT32, dropped, &stats.dropped)
LOG_ADD(LOG_UINT32, forged, &stats.forged)
LOG_ADD(LOG_UINT32, replays, &stats.replays)
LOG_ADD(LOG_UINT32, syncs, &stats.syncs)
LOG_ADD(LOG_UINT32, faults, &stats.faults)
LOG_ADD(LOG_UINT32, hovers, &stats.hovers)
LOG_ADD(LOG_UINT32, landings, &stats.landings)
LOG_ADD(LOG_UINT32, overflows, &stats.overflows)
LOG_ADD(LOG_UINT32, ignored, &stats.ignored)
LOG_ADD(LOG_UINT32, filtered, &stats.filtered)
LOG_ADD(LOG_UINT8, phase, &phase)
LOG_ADD(LOG_UINT16, node, &node)
LOG_ADD(LOG_UINT32, stackFree, &stackFree)
LOG_GROUP_STOP(dvg)

PARAM_GROUP_START(dvg)
PARAM_ADD(PARAM_UINT8, resume, &resumeRequest)
PARAM_GROUP_STOP(dvg)
