<?xml version="1.0" encoding="UTF-8"?>
<recording format="clothtool-recording" schema="1" writer="clothtool 0.1.0">
 <header>
  <units length="m" time="s" up="z"/>
  <sampling rate_hz="10"/>
  <cloth name="tiny" rows="3" cols="3" width="0.5" height="0.5" particles="9" radius="0.0015"/>
  <grasp_points>
   <grasp_point id="0" name="c0" kind="corner" particles="0"/>
   <grasp_point id="1" name="c1" kind="corner" particles="2"/>
   <grasp_point id="2" name="c2" kind="corner" particles="8"/>
   <grasp_point id="3" name="c3" kind="corner" particles="6"/>
   <grasp_point id="4" name="m01" kind="edge_mid" particles="1"/>
   <grasp_point id="5" name="m12" kind="edge_mid" particles="5"/>
   <grasp_point id="6" name="m23" kind="edge_mid" particles="7"/>
   <grasp_point id="7" name="m30" kind="edge_mid" particles="3"/>
  </grasp_points>
  <task sequence="1PC" repetition="0" seed="7">
   <state label="FL"/>
   <state label="FO_1C"/>
   <tag key="note" value="a &amp; b"/>
  </task>
 </header>
 <topology triangles="8">0 1 4 0 4 3 1 2 5 1 5 4 3 4 7 3 7 6 4 5 8 4 8 7</topology>
 <frames/>
</recording>
