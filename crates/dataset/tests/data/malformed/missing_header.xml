<?xml version="1.0" encoding="UTF-8"?>
<recording format="clothtool-recording" schema="1" writer="clothtool 0.1.0">
 <topology triangles="8">0 1 4 0 4 3 1 2 5 1 5 4 3 4 7 3 7 6 4 5 8 4 8 7</topology>
 <frames>
  <frame index="0">
   <time ns="0" s="0.0"/>
   <controller side="left" x="-0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <controller side="right" x="0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <grasp_point id="0" x="-0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="1" x="0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="2" x="0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="3" x="-0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="4" x="0.0" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="5" x="0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="6" x="0.0" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="7" x="-0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <cloth>
    <mesh>
     <vertices>
<v><p x="-0.25" y="-0.25" z="0.0015"/></v>
<v><p x="0.0" y="-0.25" z="0.0015"/></v>
<v><p x="0.25" y="-0.25" z="0.0015"/></v>
<v><p x="-0.25" y="0.0" z="0.0015"/></v>
<v><p x="0.0" y="0.0" z="0.0015"/></v>
<v><p x="0.25" y="0.0" z="0.0015"/></v>
<v><p x="-0.25" y="0.25" z="0.0015"/></v>
<v><p x="0.0" y="0.25" z="0.0015"/></v>
<v><p x="0.25" y="0.25" z="0.0015"/></v>
     </vertices>
    </mesh>
   </cloth>
  </frame>
  <frame index="1">
   <time ns="100000000" s="0.1"/>
   <controller side="left" x="-0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <controller side="right" x="0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <grasp_point id="0" x="-0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="1" x="0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="2" x="0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="3" x="-0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="4" x="0.0" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="5" x="0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="6" x="0.0" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="7" x="-0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <cloth>
    <mesh>
     <vertices>
<v><p x="-0.25" y="-0.25" z="0.0015"/></v>
<v><p x="0.0" y="-0.25" z="0.0015"/></v>
<v><p x="0.25" y="-0.25" z="0.0015"/></v>
<v><p x="-0.25" y="0.0" z="0.0015"/></v>
<v><p x="0.0" y="0.0" z="0.0015"/></v>
<v><p x="0.25" y="0.0" z="0.0015"/></v>
<v><p x="-0.25" y="0.25" z="0.0015"/></v>
<v><p x="0.0" y="0.25" z="0.0015"/></v>
<v><p x="0.25" y="0.25" z="0.0015"/></v>
     </vertices>
    </mesh>
   </cloth>
  </frame>
  <frame index="2">
   <time ns="200000000" s="0.2"/>
   <controller side="left" x="-0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <controller side="right" x="0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <grasp_point id="0" x="-0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="1" x="0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="2" x="0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="3" x="-0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="4" x="0.0" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="5" x="0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="6" x="0.0" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="7" x="-0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <cloth>
    <mesh>
     <vertices>
<v><p x="-0.25" y="-0.25" z="0.0015"/></v>
<v><p x="0.0" y="-0.25" z="0.0015"/></v>
<v><p x="0.25" y="-0.25" z="0.0015"/></v>
<v><p x="-0.25" y="0.0" z="0.0015"/></v>
<v><p x="0.0" y="0.0" z="0.0015"/></v>
<v><p x="0.25" y="0.0" z="0.0015"/></v>
<v><p x="-0.25" y="0.25" z="0.0015"/></v>
<v><p x="0.0" y="0.25" z="0.0015"/></v>
<v><p x="0.25" y="0.25" z="0.0015"/></v>
     </vertices>
    </mesh>
   </cloth>
  </frame>
 </frames>
</recording>
