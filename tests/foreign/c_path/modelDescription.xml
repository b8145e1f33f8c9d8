<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CPath" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="Foreign C FMU: the paper's circle path, with a planted failure option" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="c_path" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="false">
    <SourceFiles><File name="c_path.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"/><Unit name="m/s"/><Unit name="rad"/><Unit name="rad/s"/><Unit name="s"/>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="Pd[1]" valueReference="0" causality="output" variability="continuous" initial="calculated" description="Desired pose [x, y, z, alpha1, alpha2]"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="Pd[2]" valueReference="1" causality="output" variability="continuous" initial="calculated" description="Desired pose [x, y, z, alpha1, alpha2]"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="Pd[3]" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Desired pose [x, y, z, alpha1, alpha2]"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="Pd[4]" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Desired pose [x, y, z, alpha1, alpha2]"><Real unit="rad"/></ScalarVariable>
    <ScalarVariable name="Pd[5]" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Desired pose [x, y, z, alpha1, alpha2]"><Real unit="rad"/></ScalarVariable>
    <ScalarVariable name="Pd_dot[1]" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Desired pose rate (analytic)"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="Pd_dot[2]" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Desired pose rate (analytic)"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="Pd_dot[3]" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Desired pose rate (analytic)"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="Pd_dot[4]" valueReference="8" causality="output" variability="continuous" initial="calculated" description="Desired pose rate (analytic)"><Real unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="Pd_dot[5]" valueReference="9" causality="output" variability="continuous" initial="calculated" description="Desired pose rate (analytic)"><Real unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="size" valueReference="10" causality="parameter" variability="fixed" description="Circle radius"><Real unit="m" start="0.05"/></ScalarVariable>
    <ScalarVariable name="duration" valueReference="11" causality="parameter" variability="fixed" description="Task duration Td"><Real unit="s" start="20.0"/></ScalarVariable>
    <ScalarVariable name="tilt" valueReference="12" causality="parameter" variability="fixed" description="Circle plane tilt about x"><Real unit="rad" start="0.5235987755982988"/></ScalarVariable>
    <ScalarVariable name="start[1]" valueReference="13" causality="parameter" variability="fixed" description="Start point of the circle"><Real unit="m" start="0.0875"/></ScalarVariable>
    <ScalarVariable name="start[2]" valueReference="14" causality="parameter" variability="fixed" description="Start point of the circle"><Real unit="m" start="0"/></ScalarVariable>
    <ScalarVariable name="start[3]" valueReference="15" causality="parameter" variability="fixed" description="Start point of the circle"><Real unit="m" start="0.4362"/></ScalarVariable>
    <ScalarVariable name="orientation[1]" valueReference="16" causality="parameter" variability="fixed" description="Desired (alpha1, alpha2)"><Real unit="rad" start="0"/></ScalarVariable>
    <ScalarVariable name="orientation[2]" valueReference="17" causality="parameter" variability="fixed" description="Desired (alpha1, alpha2)"><Real unit="rad" start="1.11"/></ScalarVariable>
    <ScalarVariable name="shape" valueReference="0" causality="parameter" variability="fixed" description="Path shape (only circle here)"><String start="circle"/></ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="18" causality="parameter" variability="fixed" description="doStep fails from this time on (s; negative: never)"><Real unit="s" start="-1.0"/></ScalarVariable>
    <ScalarVariable name="time_out" valueReference="19" causality="output" variability="continuous" initial="calculated" description="Time of the last communication point"><Real unit="s"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="21" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="21" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
