# Mapping of the vendor DBC beside this file onto the roles of can_bridge (test data).
dbc: vendor_winch.dbc
roles:
  encoder_counts: {message: WENC_PositionStatus, signal: WENC_PosRaw}
  encoder_sequence: {message: WENC_PositionStatus, signal: WENC_AliveCtr}
  colour_sensor: {message: MCB_ColorSample, signal: MCB_Channel}
  colour_cycle: {message: MCB_ColorSample, signal: MCB_FrameCtr}
  colour_fault: {message: MCB_ColorSample, signal: MCB_ChannelError}
  colour_red: {message: MCB_ColorSample, signal: MCB_R}
  colour_green: {message: MCB_ColorSample, signal: MCB_G}
  colour_blue: {message: MCB_ColorSample, signal: MCB_B}
  colour_heartbeat_state: {message: MCB_Alive, signal: MCB_NodeState}
  colour_heartbeat_error: {message: MCB_Alive, signal: MCB_ErrCode}
