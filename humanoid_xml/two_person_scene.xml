<mujoco model="intergen_phys_two_person">
  <compiler angle="radian"/>

  <option timestep="0.00416667"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="2d" colorspace="auto" name="grid" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.7 0.72" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" type="plane" conaffinity="6" material="grid"/>
    <camera name="side" quat="0.796753 0.604305 0 0" pos="0 -5.5 1.6"/>
    <camera name="top" pos="0 0 7"/>
    <light name="key" pos="0 -3 5" dir="0 0.447214 -0.894427" diffuse="0.8 0.8 0.8"/>
    <light name="fill" pos="3 3 4" dir="-0.408248 -0.408248 -0.816497" diffuse="0.4 0.4 0.4"/>
    <body name="a_pelvis" pos="0 0 1">
      <joint name="a_root" type="free"/>
      <geom name="a_hips" size="0.085 0.0686129" pos="-0.00555 0.0009 -0.09095" quat="0.704784 -0.709304 -0.0129246 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
      <geom name="a_belly" size="0.09 0.0560766" pos="-0.01335 -0.00125 0.05445" quat="0.120431 -0.0925467 0.988398 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
      <body name="a_L_hip_attach">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="a_L_hip_attach" type="ball"/>
        <body name="a_L_hip" pos="-0.0068 0.0695 -0.0914">
          <joint name="a_L_hip" type="ball"/>
          <geom name="a_L_thigh" size="0.07 0.188396" pos="-0.00225 0.01715 -0.1876" quat="0.998944 0.045564 0.00597779 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
          <body name="a_L_knee" pos="-0.0045 0.0343 -0.3752">
            <joint name="a_L_knee" type="ball"/>
            <geom name="a_L_shin" size="0.045 0.19038" pos="-0.02185 -0.0068 -0.189" quat="0.998186 -0.0178914 0.0574894 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
            <body name="a_L_ankle" pos="-0.0437 -0.0136 -0.398">
              <joint name="a_L_ankle" type="ball"/>
              <geom name="a_L_foot" size="0.025 0.095566" pos="0.04465 0.0132 -0.0308" quat="0.707107 0.0976687 -0.700329 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
              <body name="a_L_foot" pos="0.1193 0.0264 -0.0558">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="a_L_foot" type="ball"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="a_R_hip_attach">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="a_R_hip_attach" type="ball"/>
        <body name="a_R_hip" pos="-0.0043 -0.0677 -0.0905">
          <joint name="a_R_hip" type="ball"/>
          <geom name="a_R_thigh" size="0.07 0.192308" pos="-0.00445 -0.01915 -0.1913" quat="0.998689 -0.0498554 0.0115852 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
          <body name="a_R_knee" pos="-0.0089 -0.0383 -0.3826">
            <joint name="a_R_knee" type="ball"/>
            <geom name="a_R_shin" size="0.045 0.190542" pos="-0.02115 0.0079 -0.1892" quat="0.998237 0.0207669 0.0555975 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
            <body name="a_R_ankle" pos="-0.0423 0.0158 -0.3984">
              <joint name="a_R_ankle" type="ball"/>
              <geom name="a_R_foot" size="0.025 0.0974808" pos="0.04665 -0.0127 -0.0231" quat="0.707107 -0.0921233 -0.70108 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
              <body name="a_R_foot" pos="0.1233 -0.0254 -0.0481">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="a_R_foot" type="ball"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="a_spine1_attach">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="a_spine1_attach" type="ball"/>
        <body name="a_spine1" pos="-0.0267 -0.0025 0.1089">
          <joint name="a_spine1" type="ball"/>
          <geom name="a_waist" size="0.09 0.0676581" pos="0.00055 0.00275 0.0676" quat="0.0207297 0.98037 -0.196074 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
          <body name="a_spine2" pos="0.0011 0.0055 0.1352">
            <joint name="a_spine2" type="ball"/>
            <geom name="a_chest" size="0.1 0.0293506" pos="0.0127 0.00075 0.02645" quat="0.222289 0.0574775 -0.973285 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
            <body name="a_spine3" pos="0.0254 0.0015 0.0529">
              <joint name="a_spine3" type="ball"/>
              <geom name="a_upper_chest" size="0.075 0.109089" pos="-0.02145 -0.0014 0.10695" quat="0.0990101 -0.0648095 0.992974 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
              <geom name="a_shoulders" size="0.06 0.0803446" pos="-0.03635 -0.0015 0.12025" quat="0.713459 -0.700422 0.0196258 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
              <body name="a_neck_attach">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="a_neck_attach" type="ball"/>
                <body name="a_neck" pos="-0.0429 -0.0028 0.2139">
                  <joint name="a_neck" type="ball"/>
                  <geom name="a_neck" size="0.05 0.0414841" pos="0.02565 0.0026 0.0325" quat="0.329065 0.0952313 -0.939493 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                  <body name="a_head" pos="0.0513 0.0052 0.065">
                    <joint name="a_head" type="ball"/>
                    <geom name="a_head" size="0.1" pos="0.02 0 0.08" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                  </body>
                </body>
              </body>
              <body name="a_L_collar_attach">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="a_L_collar_attach" type="ball"/>
                <body name="a_L_collar" pos="-0.0341 0.0788 0.1217">
                  <joint name="a_L_collar" type="ball"/>
                  <geom name="a_L_clavicle" size="0.05 0.0481935" pos="-0.00445 0.0455 0.01525" quat="0.584623 0.807453 0.0789707 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                  <body name="a_L_shoulder" pos="-0.0089 0.091 0.0305">
                    <joint name="a_L_shoulder" type="ball"/>
                    <geom name="a_L_upper_arm" size="0.045 0.130683" pos="-0.01375 0.1298 -0.0064" quat="0.724215 0.685738 0.0726417 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                    <body name="a_L_elbow" pos="-0.0275 0.2596 -0.0128">
                      <joint name="a_L_elbow" type="ball"/>
                      <geom name="a_L_forearm" size="0.035 0.124683" pos="-0.0006 0.1246 0.0045" quat="0.694229 0.719746 0.00346587 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                      <body name="a_L_wrist" pos="-0.0012 0.2492 0.009">
                        <joint name="a_L_wrist" type="ball"/>
                        <geom name="a_L_hand" size="0.03 0.0704997" pos="-0.00033926 0.070453 0.00254445" quat="0.694229 0.719746 0.00346587 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
              <body name="a_R_collar_attach">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="a_R_collar_attach" type="ball"/>
                <body name="a_R_collar" pos="-0.0386 -0.0818 0.1188">
                  <joint name="a_R_collar" type="ball"/>
                  <geom name="a_R_clavicle" size="0.05 0.0508959" pos="-0.00455 -0.048 0.0163" quat="0.582983 -0.808858 0.076673 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                  <body name="a_R_shoulder" pos="-0.0091 -0.096 0.0326">
                    <joint name="a_R_shoulder" type="ball"/>
                    <geom name="a_R_upper_arm" size="0.045 0.127481" pos="-0.01075 -0.12685 -0.0067" quat="0.725451 -0.685816 0.05812 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                    <body name="a_R_elbow" pos="-0.0215 -0.2537 -0.0134">
                      <joint name="a_R_elbow" type="ball"/>
                      <geom name="a_R_forearm" size="0.035 0.12774" pos="-0.0028 -0.12765 0.0039" quat="0.696229 -0.717647 0.0157416 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                      <body name="a_R_wrist" pos="-0.0056 -0.2553 0.0078">
                        <joint name="a_R_wrist" type="ball"/>
                        <geom name="a_R_hand" size="0.03 0.0704997" pos="-0.00154532 -0.0704499 0.00215241" quat="0.696229 -0.717647 0.0157416 0" type="capsule" contype="2" conaffinity="5" margin="0.02" rgba="0.25 0.45 0.85 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="b_pelvis" pos="0 0 1">
      <joint name="b_root" type="free"/>
      <geom name="b_hips" size="0.085 0.0686129" pos="-0.00555 0.0009 -0.09095" quat="0.704784 -0.709304 -0.0129246 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
      <geom name="b_belly" size="0.09 0.0560766" pos="-0.01335 -0.00125 0.05445" quat="0.120431 -0.0925467 0.988398 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
      <body name="b_L_hip_attach">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="b_L_hip_attach" type="ball"/>
        <body name="b_L_hip" pos="-0.0068 0.0695 -0.0914">
          <joint name="b_L_hip" type="ball"/>
          <geom name="b_L_thigh" size="0.07 0.188396" pos="-0.00225 0.01715 -0.1876" quat="0.998944 0.045564 0.00597779 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
          <body name="b_L_knee" pos="-0.0045 0.0343 -0.3752">
            <joint name="b_L_knee" type="ball"/>
            <geom name="b_L_shin" size="0.045 0.19038" pos="-0.02185 -0.0068 -0.189" quat="0.998186 -0.0178914 0.0574894 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
            <body name="b_L_ankle" pos="-0.0437 -0.0136 -0.398">
              <joint name="b_L_ankle" type="ball"/>
              <geom name="b_L_foot" size="0.025 0.095566" pos="0.04465 0.0132 -0.0308" quat="0.707107 0.0976687 -0.700329 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
              <body name="b_L_foot" pos="0.1193 0.0264 -0.0558">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="b_L_foot" type="ball"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="b_R_hip_attach">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="b_R_hip_attach" type="ball"/>
        <body name="b_R_hip" pos="-0.0043 -0.0677 -0.0905">
          <joint name="b_R_hip" type="ball"/>
          <geom name="b_R_thigh" size="0.07 0.192308" pos="-0.00445 -0.01915 -0.1913" quat="0.998689 -0.0498554 0.0115852 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
          <body name="b_R_knee" pos="-0.0089 -0.0383 -0.3826">
            <joint name="b_R_knee" type="ball"/>
            <geom name="b_R_shin" size="0.045 0.190542" pos="-0.02115 0.0079 -0.1892" quat="0.998237 0.0207669 0.0555975 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
            <body name="b_R_ankle" pos="-0.0423 0.0158 -0.3984">
              <joint name="b_R_ankle" type="ball"/>
              <geom name="b_R_foot" size="0.025 0.0974808" pos="0.04665 -0.0127 -0.0231" quat="0.707107 -0.0921233 -0.70108 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
              <body name="b_R_foot" pos="0.1233 -0.0254 -0.0481">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="b_R_foot" type="ball"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="b_spine1_attach">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="b_spine1_attach" type="ball"/>
        <body name="b_spine1" pos="-0.0267 -0.0025 0.1089">
          <joint name="b_spine1" type="ball"/>
          <geom name="b_waist" size="0.09 0.0676581" pos="0.00055 0.00275 0.0676" quat="0.0207297 0.98037 -0.196074 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
          <body name="b_spine2" pos="0.0011 0.0055 0.1352">
            <joint name="b_spine2" type="ball"/>
            <geom name="b_chest" size="0.1 0.0293506" pos="0.0127 0.00075 0.02645" quat="0.222289 0.0574775 -0.973285 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
            <body name="b_spine3" pos="0.0254 0.0015 0.0529">
              <joint name="b_spine3" type="ball"/>
              <geom name="b_upper_chest" size="0.075 0.109089" pos="-0.02145 -0.0014 0.10695" quat="0.0990101 -0.0648095 0.992974 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
              <geom name="b_shoulders" size="0.06 0.0803446" pos="-0.03635 -0.0015 0.12025" quat="0.713459 -0.700422 0.0196258 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
              <body name="b_neck_attach">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="b_neck_attach" type="ball"/>
                <body name="b_neck" pos="-0.0429 -0.0028 0.2139">
                  <joint name="b_neck" type="ball"/>
                  <geom name="b_neck" size="0.05 0.0414841" pos="0.02565 0.0026 0.0325" quat="0.329065 0.0952313 -0.939493 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                  <body name="b_head" pos="0.0513 0.0052 0.065">
                    <joint name="b_head" type="ball"/>
                    <geom name="b_head" size="0.1" pos="0.02 0 0.08" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                  </body>
                </body>
              </body>
              <body name="b_L_collar_attach">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="b_L_collar_attach" type="ball"/>
                <body name="b_L_collar" pos="-0.0341 0.0788 0.1217">
                  <joint name="b_L_collar" type="ball"/>
                  <geom name="b_L_clavicle" size="0.05 0.0481935" pos="-0.00445 0.0455 0.01525" quat="0.584623 0.807453 0.0789707 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                  <body name="b_L_shoulder" pos="-0.0089 0.091 0.0305">
                    <joint name="b_L_shoulder" type="ball"/>
                    <geom name="b_L_upper_arm" size="0.045 0.130683" pos="-0.01375 0.1298 -0.0064" quat="0.724215 0.685738 0.0726417 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                    <body name="b_L_elbow" pos="-0.0275 0.2596 -0.0128">
                      <joint name="b_L_elbow" type="ball"/>
                      <geom name="b_L_forearm" size="0.035 0.124683" pos="-0.0006 0.1246 0.0045" quat="0.694229 0.719746 0.00346587 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                      <body name="b_L_wrist" pos="-0.0012 0.2492 0.009">
                        <joint name="b_L_wrist" type="ball"/>
                        <geom name="b_L_hand" size="0.03 0.0704997" pos="-0.00033926 0.070453 0.00254445" quat="0.694229 0.719746 0.00346587 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
              <body name="b_R_collar_attach">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="b_R_collar_attach" type="ball"/>
                <body name="b_R_collar" pos="-0.0386 -0.0818 0.1188">
                  <joint name="b_R_collar" type="ball"/>
                  <geom name="b_R_clavicle" size="0.05 0.0508959" pos="-0.00455 -0.048 0.0163" quat="0.582983 -0.808858 0.076673 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                  <body name="b_R_shoulder" pos="-0.0091 -0.096 0.0326">
                    <joint name="b_R_shoulder" type="ball"/>
                    <geom name="b_R_upper_arm" size="0.045 0.127481" pos="-0.01075 -0.12685 -0.0067" quat="0.725451 -0.685816 0.05812 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                    <body name="b_R_elbow" pos="-0.0215 -0.2537 -0.0134">
                      <joint name="b_R_elbow" type="ball"/>
                      <geom name="b_R_forearm" size="0.035 0.12774" pos="-0.0028 -0.12765 0.0039" quat="0.696229 -0.717647 0.0157416 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                      <body name="b_R_wrist" pos="-0.0056 -0.2553 0.0078">
                        <joint name="b_R_wrist" type="ball"/>
                        <geom name="b_R_hand" size="0.03 0.0704997" pos="-0.00154532 -0.0704499 0.00215241" quat="0.696229 -0.717647 0.0157416 0" type="capsule" contype="4" conaffinity="3" margin="0.02" rgba="0.9 0.55 0.2 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
