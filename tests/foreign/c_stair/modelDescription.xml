<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CStair" guid="{5d0c2f7e-8a41-4d3b-9b6e-c0c0c0c00002}"
  description="Test FMU in C: a stair counter that terminates the simulation itself at stop_at" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="c_stair" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false">
    <SourceFiles><File name="c_stair.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors, with their reason"/>
    <Category name="logStatusDiscard" description="Discarded calls, e.g. the step that reaches stop_at"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <ScalarVariable name="counter" valueReference="0" causality="output" variability="discrete" initial="exact" description="1 plus the whole seconds passed since the start"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="ramp" valueReference="0" causality="output" variability="continuous" initial="calculated" description="The FMU time"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="stop_at" valueReference="1" causality="parameter" variability="fixed" description="The FMU ends the simulation here (fmi2Discard + fmi2Terminated)"><Real unit="s" start="9.0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
