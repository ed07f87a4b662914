<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 policy of cable_vernier for the robot of config/bringup_cdpr4.yaml (winch1..winch4,
     its cdpr_monitor of config/robots/cdpr4.yaml) and config/bringup_cdpr4_can.yaml. One enclave (one security identity: certificate and
     permissions) per process; each node's rights are its profile in nodes/, with names
     relative to the profile's namespace, so another robot changes the ns attributes and the
     winch list, not the node profiles. Grants exactly what each node creates (checked by
     test/test_security.py); everything else is denied. Steps: doc/deployment.md, section
     "Who may move a drum". -->
<policy version="0.2.0" xmlns:xi="http://www.w3.org/2001/XInclude">
  <enclaves>
    <!-- winch_estimator of winch1 as a process of its own -->
    <enclave path="/cable_vernier/winch1/winch_estimator">
      <profiles>
        <profile ns="/winch1" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <!-- winch_sim of winch1 as a process of its own -->
    <enclave path="/cable_vernier/winch1/winch_sim">
      <profiles>
        <profile ns="/winch1" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/cable_vernier/winch2/winch_estimator">
      <profiles>
        <profile ns="/winch2" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/cable_vernier/winch2/winch_sim">
      <profiles>
        <profile ns="/winch2" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/cable_vernier/winch3/winch_estimator">
      <profiles>
        <profile ns="/winch3" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/cable_vernier/winch3/winch_sim">
      <profiles>
        <profile ns="/winch3" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/cable_vernier/winch4/winch_estimator">
      <profiles>
        <profile ns="/winch4" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/cable_vernier/winch4/winch_sim">
      <profiles>
        <profile ns="/winch4" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <!-- the can_bridge of config/bringup_cdpr4_can.yaml as a process of its own -->
    <enclave path="/cable_vernier/can_bridge">
      <profiles>
        <profile ns="/" node="can_bridge">
          <xi:include href="nodes/can_bridge.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <!-- cdpr_monitor of config/robots/cdpr4.yaml as a process of its own -->
    <enclave path="/cable_vernier/cdpr_monitor">
      <profiles>
        <profile ns="/" node="cdpr_monitor">
          <xi:include href="nodes/cdpr_monitor.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <!-- cable-vernier bringup config/bringup_cdpr4.yaml: every node in one process (the
         winches and the cdpr_monitor of its monitor section) -->
    <enclave path="/cable_vernier/bringup">
      <profiles>
        <profile ns="/winch1" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch1" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch2" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch2" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch3" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch3" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch4" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch4" node="winch_sim">
          <xi:include href="nodes/winch_sim.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/" node="cdpr_monitor">
          <xi:include href="nodes/cdpr_monitor.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <!-- cable-vernier bringup config/bringup_cdpr4_can.yaml: estimators and can_bridge -->
    <enclave path="/cable_vernier/bringup_can">
      <profiles>
        <profile ns="/winch1" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch2" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch3" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch4" node="winch_estimator">
          <xi:include href="nodes/winch_estimator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/" node="can_bridge">
          <xi:include href="nodes/can_bridge.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
    <!-- cable-vernier auto-init / reset: may call ~/auto_init and ~/reset of winch1..4 -->
    <enclave path="/cable_vernier/operator">
      <profiles>
        <profile ns="/winch1" node="cable_vernier_operator">
          <xi:include href="nodes/operator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch2" node="cable_vernier_operator">
          <xi:include href="nodes/operator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch3" node="cable_vernier_operator">
          <xi:include href="nodes/operator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
        <profile ns="/winch4" node="cable_vernier_operator">
          <xi:include href="nodes/operator.xml" xpointer="xpointer(/profile/*)"/>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
