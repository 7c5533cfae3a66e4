/*
 * dvg app task: team-state packets from the app channel (CRTP port 13) go
 * to the Rust app; its commands become commander setpoints. Protocol:
 * docs/protocol.md. Agent index, speed and height are set at build time.
 */
#include <string.h>

#include "app.h"
#include "app_channel.h"
#include "commander.h"
#include "debug.h"
#include "FreeRTOS.h"
#include "task.h"

#include "dvg_app.h"

#define DEBUG_MODULE "DVG"

#ifndef DVG_AGENT
#define DVG_AGENT 0
#endif
#ifndef DVG_SPEED
#define DVG_SPEED 0.3f
#endif
#ifndef DVG_HEIGHT
#define DVG_HEIGHT 0.5f
#endif

static void send(const DvgCommand *c)
{
  static setpoint_t sp;
  switch (c->kind) {
  case DVG_VELOCITY:
  case DVG_HOVER:
    memset(&sp, 0, sizeof(sp));
    sp.mode.x = modeVelocity;
    sp.mode.y = modeVelocity;
    sp.mode.z = modeAbs;
    sp.mode.yaw = modeVelocity;
    sp.velocity.x = c->kind == DVG_VELOCITY ? c->vx : 0.0f;
    sp.velocity.y = c->kind == DVG_VELOCITY ? c->vy : 0.0f;
    sp.position.z = DVG_HEIGHT;
    sp.velocity_body = false;
    commanderSetSetpoint(&sp, COMMANDER_PRIORITY_EXTRX);
    break;
  case DVG_STOP:
    memset(&sp, 0, sizeof(sp)); /* all modes disabled, no thrust */
    commanderSetSetpoint(&sp, COMMANDER_PRIORITY_EXTRX);
    break;
  default: /* DVG_KEEP: the last setpoint stands */
    break;
  }
}

void appMain(void)
{
  if (dvg_app_init(DVG_AGENT, DVG_SPEED) != 0) {
    DEBUG_PRINT("blob rejected or agent %d not in the team\n", DVG_AGENT);
    return;
  }
  DEBUG_PRINT("running, agent %d\n", DVG_AGENT);
  uint8_t packet[APPCHANNEL_MTU];
  while (1) {
    size_t n = appchannelReceiveDataPacket(packet, sizeof(packet), 10);
    uint32_t now = T2M(xTaskGetTickCount());
    DvgCommand c = n > 0 ? dvg_app_on_packet(packet, n, now) : dvg_app_tick(now);
    send(&c);
    if (c.kind == DVG_VELOCITY) {
      /* Answer with the node acted in, for the host's team check. */
      uint8_t reply[4] = { (uint8_t)c.seq, (uint8_t)(c.seq >> 8), (uint8_t)c.node, (uint8_t)(c.node >> 8) };
      appchannelSendDataPacket(reply, sizeof(reply));
    }
  }
}
